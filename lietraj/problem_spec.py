"""What a problem asks, apart from its robot and representation: :class:`ProblemSpec`, the one list of a
problem's options with their defaults and checks, and the two small specs it holds (:class:`HintSpec`,
:class:`SuccessSpec`). A task file (:mod:`lietraj.tasks`), :func:`~lietraj.problem.build_problem` and
:class:`~lietraj.problem.Problem` share it."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .formulation import Costs, Formulation, Target
from .links import CLEARANCE_MARGIN
from .phases import Phase, check_duration, check_total_duration
from .sim import CONTROLLERS
from .terrain import FLAT, Terrain


@dataclass(frozen=True)
class HintSpec:
    """Warm-start hint of a phase list: over phase ``phase`` (its nodes, to the next phase's first) turn
    the base about the world ``axis`` by ``angle`` (rad); with ``ramp`` growing from 0, else all at once."""

    phase: int
    angle: float
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    ramp: bool = True


@dataclass(frozen=True)
class SuccessSpec:
    """What task success asks beyond converging to the target: a full turn about ``flip_axis`` (world),
    or the base upside down over most of phase ``inverted_phase``."""

    flip_axis: tuple[float, float, float] | None = None
    inverted_phase: int | None = None


@dataclass(frozen=True, kw_only=True)
class ProblemSpec:
    """What a problem asks, apart from its robot and representation: the one list of a problem's options,
    with their defaults and their checks, shared by a task file (:class:`lietraj.tasks.TaskSpec`),
    :func:`build_problem` (its keywords) and :class:`Problem` (which adds what they mean on the nodes).

    ``phases`` (:class:`Phase`) at step ``h`` (s; a phase's own step where it has one); the ``target`` pose
    (:class:`~lietraj.formulation.Target`), the cost's weights ``costs``, the rows' forms ``formulation``;
    ``name`` names the problem. ``force_rate`` (N per node of step h) bounds each force component's change
    between nodes (None: unbounded). ``torque_rate`` (1/s) bounds each joint torque's change per second to that
    share of the joint's effort limit, |tau_{k+1} - tau_k| <= torque_rate effortLimit h_k (None: unbounded;
    10: a joint may go from no torque to its limit in 0.1 s, no faster). ``hint`` turns the warm start's base over one phase; ``success`` adds
    to task success (a full turn, the base upside down). ``body_clearance`` keeps every joint origin above
    the ground, not only the free contact points (a tuple of joint-name patterns: those joints' origins,
    e.g. ``("*_wrist_*",)``; None: a flip's choice, :func:`~lietraj.flip.flip_clearance`), by the radius of
    the link capsules they end plus ``clearance_margin`` (m, :func:`~lietraj.links.clearance_heights`): on flat
    ground the links then clear it by that much, room for a controller's tracking error. ``terrain`` is the ground. ``upside_down_phase`` adds a row that holds the base
    upside down (its up axis below the horizon) at that phase's middle node: what makes a flip a flip for
    the NLP. ``flip_tilt`` (rad, with ``success.flip_axis``) holds the base's axis along the flip axis
    within that angle of it at every node: the turn stays about that axis. A phase's duration may be a
    range (:class:`Phase`): the NLP then chooses it; ``total_duration`` (lower, upper) s bounds the sum of
    all phases' durations. ``limit_share`` (0 < s <= 1) keeps each joint's torque and speed within that
    share of its limit, and ``friction_share`` each contact force within that share of the friction
    coefficient: the rest is a controller's headroom (the verifier and the simulator keep the full limits).
    ``max_iter`` is the solve's Ipopt iteration limit (None: the solver's, 200), for a problem known to need more
    (``lietraj solve --max-iter`` and a solve's own ``max_iter`` option win). ``controller`` names the built-in
    controller that runs the plan in MuJoCo (one of :data:`lietraj.sim.CONTROLLERS` but ``auto``; None: ``auto``'s rule), for a plan
    measured to run under another (``--controller`` wins). A task file left without a key gets
    these defaults (:mod:`lietraj.tasks`).
    """

    phases: tuple[Phase, ...]
    h: float
    name: str = "custom"
    target: Target = Target()
    costs: Costs = Costs()
    formulation: Formulation = Formulation()
    force_rate: float | None = None
    torque_rate: float | None = None
    hint: HintSpec | None = None
    success: SuccessSpec = SuccessSpec()
    body_clearance: bool | tuple[str, ...] | None = False
    clearance_margin: float = CLEARANCE_MARGIN
    terrain: Terrain = FLAT
    upside_down_phase: int | None = None
    flip_tilt: float | None = None
    total_duration: tuple[float, float] | None = None
    limit_share: float = 1.0
    friction_share: float = 1.0
    max_iter: int | None = None
    controller: str | None = None

    def __post_init__(self) -> None:
        """Check each option (what needs the robot, :func:`build_problem` checks); lists become tuples."""
        if not (np.isfinite(self.h) and self.h > 0):
            raise ValueError(f"time step h must be positive, got {self.h}")
        object.__setattr__(self, "h", float(self.h))
        if isinstance(self.phases, (str, bytes)) or not isinstance(self.phases, Sequence) \
                or not all(isinstance(phase, Phase) for phase in self.phases):
            raise TypeError(f"phases must be a list of Phase (the step is the keyword h=), got {self.phases!r}")
        if not self.phases:
            raise ValueError("a problem needs at least one phase")
        object.__setattr__(self, "phases", tuple(self.phases))
        for i, phase in enumerate(self.phases):
            check_duration(phase, i)
            step = phase.step(self.h)
            if not (np.isfinite(step) and step > 0):
                raise ValueError(f"phase {i} has a non-positive step h = {step}")
        for option, kind in (("target", Target), ("costs", Costs), ("formulation", Formulation), ("success", SuccessSpec),
                             ("terrain", Terrain)):
            if not isinstance(getattr(self, option), kind):
                raise TypeError(f"{option} must be a {kind.__name__}, got {getattr(self, option)!r}")
        if self.hint is not None and not isinstance(self.hint, HintSpec):
            raise TypeError(f"hint must be a HintSpec or None, got {self.hint!r}")
        if self.force_rate is not None and not self.force_rate > 0:
            raise ValueError(f"force_rate must be positive (N per node) or None, got {self.force_rate}")
        if self.torque_rate is not None and not (np.isfinite(self.torque_rate) and self.torque_rate > 0):
            raise ValueError(f"torque_rate must be positive (effort limits per second) or None, got {self.torque_rate}")
        if not isinstance(self.body_clearance, (bool, type(None))):
            if isinstance(self.body_clearance, str) or not all(isinstance(p, str) for p in self.body_clearance):
                raise ValueError(f"body_clearance must be true, false or a list of joint-name patterns, got {self.body_clearance!r}")
            object.__setattr__(self, "body_clearance", tuple(self.body_clearance))
        if not (np.isfinite(self.clearance_margin) and self.clearance_margin >= 0):
            raise ValueError(f"clearance_margin must be a distance >= 0 (m), got {self.clearance_margin}")
        object.__setattr__(self, "clearance_margin", float(self.clearance_margin))
        for what, index in (("orientation hint", None if self.hint is None else self.hint.phase),
                            ("inverted", self.success.inverted_phase), ("upside-down", self.upside_down_phase)):
            if index is not None and not 0 <= index < len(self.phases):
                raise ValueError(f"{what} phase {index} does not exist (phases 0..{len(self.phases) - 1})")
        if self.flip_tilt is not None:
            if self.success.flip_axis is None:
                raise ValueError("flip_tilt needs a flip axis (success.flip_axis) to hold the turn about")
            if not 0.0 < self.flip_tilt < 0.5 * np.pi:
                raise ValueError(f"flip_tilt must lie strictly between 0 and pi/2 rad, got {self.flip_tilt}")
        object.__setattr__(self, "total_duration", check_total_duration(self.total_duration, list(self.phases)))
        for share in ("limit_share", "friction_share"):
            if not 0.0 < getattr(self, share) <= 1.0:
                raise ValueError(f"{share} must be in (0, 1], got {getattr(self, share)}")
            object.__setattr__(self, share, float(getattr(self, share)))
        if self.max_iter is not None and not (isinstance(self.max_iter, int) and not isinstance(self.max_iter, bool) and self.max_iter >= 1):
            raise ValueError(f"max_iter must be a whole number of at least 1, got {self.max_iter!r}")
        named = [name for name in CONTROLLERS if name != "auto"]
        if self.controller is not None and self.controller not in named:
            raise ValueError(f"controller must be one of {', '.join(named)}, got {self.controller!r}")

    def options(self) -> dict:
        """The options by name (:class:`ProblemSpec`'s fields only, also of a subclass such as a task file's)."""
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(ProblemSpec)}
