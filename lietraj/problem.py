"""What a trajectory-optimisation problem is: robot, representation, schedule, boundaries, weights.

A :class:`Problem` is constant; its transcription's layout is
:mod:`lietraj.layout`, and everything an evaluation writes into lives in the
transcription's workspace (:mod:`lietraj.workspace`). Interval k (node k to
k + 1) lasts ``steps[k]``: the step of the phase holding it (a phase's own, else
the problem's h); ``schedule[k]`` is the tuple of contact-point frames in contact at node k.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from .formulation import (CONTACT_ROW_FORMS, DYNAMICS_FORMS, FORCE_BOUND_FORMS, FORCE_NORM_SMOOTHING,  # noqa: F401 (lietraj.problem's names)
                          INDEPENDENT_ROWS_FROM_NODES, INTEGRATION_FORMS, WARM_START_CONTACTS, Costs, Formulation, Target,
                          resolve_contact_rows)
from .links import clearance_heights
from .phases import FreeDuration, Phase, check_duration, check_total_duration, node_steps, phase_nodes
from .representations import Representation, get_representation, takes_representation
from .boundary_checks import check_configuration, check_stance
from .robots import Robot
from .terrain import FLAT, Terrain

FORCE_LIMIT_IN_WEIGHTS = 1.5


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


@dataclass(frozen=True)
class OrientationHint:
    """Warm-start hint: over nodes first..last turn the base about the world ``axis`` (unit) by ``angle`` (rad).

    With ``ramp`` the angle grows linearly from 0 at ``first`` to ``angle`` at
    ``last``; without, every hinted node has the full angle.
    """

    first: int
    last: int
    axis: tuple[float, float, float]
    angle: float
    ramp: bool = True

    def angle_at(self, node: int) -> float | None:
        if not self.first <= node <= self.last:
            return None
        return self.angle * (node - self.first) / max(1, self.last - self.first) if self.ramp else self.angle


@dataclass
class Problem:
    """One problem: robot, representation, step h (s), contact schedule per node, boundaries, weights.

    ``steps`` (N,) is each interval's step (s): h, or its phase's own step; for a phase whose duration is
    a decision (``free_durations``), its nominal step (the warm start's), the step at a decision vector
    being :meth:`steps_at` its durations. ``phase_intervals`` (first, count) places each phase's
    intervals; ``total_duration`` (lower, upper) s bounds the sum of the phases' durations.

    Made by :func:`build_problem`.
    ``start_q`` and ``target_q`` are (nq,) Pinocchio configurations; the cost's
    joint posture is the robot's stance, its weights ``costs``; ``formulation`` the forms of the rows and
    of the warm start (:class:`~lietraj.formulation.Formulation`); ``force_rate`` (N per node of step h) bounds each
    force component's change between nodes (None: unbounded).
    ``clearance_points`` are frames that never touch the ground and stay above
    it at every node, each ``clearance_heights`` (m, default 0) above it; ``terrain`` is the ground (:mod:`lietraj.terrain`), ``mu``
    its friction coefficient (the ground's); ``inverted_nodes`` (first, last) is where task success asks
    for the base upside down; at ``upside_down_nodes`` a constraint row holds the base's up axis below
    the horizon (:mod:`lietraj.constraints.upside_down`); ``flip_plane`` (axis, tilt) holds the base's axis
    along the flip axis within ``tilt`` (rad) of it at every node. ``limit_share`` is the share of each
    joint's torque and velocity limit the plan may use (1: all of it): the rest is a controller's headroom.
    """

    name: str
    robot: Robot
    representation: Representation
    h: float
    schedule: list[tuple[str, ...]]
    start_q: np.ndarray
    target_q: np.ndarray
    costs: Costs
    formulation: Formulation
    force_rate: float | None
    orientation_hint: OrientationHint | None
    flip_axis: np.ndarray | None
    clearance_points: tuple[str, ...]
    inverted_nodes: tuple[int, int] | None
    terrain: Terrain = FLAT
    upside_down_nodes: tuple[int, ...] = ()
    steps: np.ndarray | None = None
    flip_plane: tuple[tuple[float, float, float], float] | None = None
    phase_intervals: tuple[tuple[int, int], ...] = ()
    free_durations: tuple[FreeDuration, ...] = ()
    total_duration: tuple[float, float] | None = None
    clearance_heights: tuple[float, ...] = ()
    limit_share: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.limit_share <= 1.0:
            raise ValueError(f"limit_share must be in (0, 1], got {self.limit_share}")
        if not self.clearance_heights:
            self.clearance_heights = (0.0,) * len(self.clearance_points)
        if len(self.clearance_heights) != len(self.clearance_points):
            raise ValueError(f"clearance_heights must hold one height per clearance point ({len(self.clearance_points)}), "
                             f"got {len(self.clearance_heights)}")
        if self.steps is None:
            self.steps = np.full(len(self.schedule) - 1, self.h)
        if not self.phase_intervals:
            self.phase_intervals = ((0, len(self.schedule) - 1),)
        if self.steps.shape != (len(self.schedule) - 1,):
            raise ValueError(f"steps must hold one step per interval ({len(self.schedule) - 1}), got shape {self.steps.shape}")

    def with_formulation(self, **forms: str) -> Problem:
        """The same problem with some of its formulation's forms changed (checked: :class:`Formulation`)."""
        return dataclasses.replace(self, formulation=dataclasses.replace(self.formulation, **forms))

    @property
    def n_nodes(self) -> int:
        return len(self.schedule)

    @property
    def contact_rows(self) -> str:
        """The contact rows this problem's NLP has, ``all`` or ``independent``: its formulation's form, ``auto`` resolved
        at its node count (:func:`~lietraj.formulation.resolve_contact_rows`)."""
        return resolve_contact_rows(self.formulation.contact_rows, self.n_nodes)

    @property
    def mu(self) -> float:
        """The ground's friction coefficient (blocks may have their own: :meth:`Terrain.friction_at`)."""
        return self.terrain.friction

    @property
    def weight(self) -> float:
        """m g in newtons."""
        return self.robot.weight

    @property
    def force_limit(self) -> float:
        """Bound on each contact force's norm: 1.5 m g."""
        return FORCE_LIMIT_IN_WEIGHTS * self.weight

    @property
    def force_rate_bounds(self) -> np.ndarray | None:
        """(N,) the force-rate bound over each interval, N: ``force_rate`` (per step h) scaled by the
        interval's step, so that the bound per second is the same everywhere (None: unbounded)."""
        return None if self.force_rate is None else self.force_rate * (self.steps / self.h)

    @property
    def uniform(self) -> bool:
        """Every interval has the problem's step h."""
        return bool(np.all(self.steps == self.h))

    @property
    def times(self) -> np.ndarray:
        """(N+1,) node times, s (k h exactly where every step is h)."""
        return self.h * np.arange(self.n_nodes) if self.uniform else np.concatenate([[0.0], np.cumsum(self.steps)])

    @property
    def node_steps(self) -> np.ndarray:
        """(N+1,) :func:`node_steps` of the problem's steps."""
        return node_steps(self.steps)

    @property
    def free_intervals(self) -> np.ndarray:
        """The intervals of the phases whose duration is a decision, in order: each has its own step variable."""
        return np.array([k for f in self.free_durations for k in range(f.first, f.first + f.count)], dtype=int)

    @property
    def free_step_bounds(self) -> np.ndarray:
        """(free intervals, 2) each free interval's step bounds: its phase's duration range over its count."""
        return np.array([(f.lower / f.count, f.upper / f.count) for f in self.free_durations for _ in range(f.count)]).reshape(-1, 2)

    def steps_at(self, free_steps: np.ndarray) -> np.ndarray:
        """(N,) the intervals' steps with the free intervals' (:attr:`free_intervals`) at ``free_steps``."""
        steps = self.steps.copy()
        steps[self.free_intervals] = free_steps
        return steps

    def steps_of(self, durations: np.ndarray) -> np.ndarray:
        """(N,) the intervals' steps when the free phases last ``durations`` (one per ``free_durations``), evenly."""
        steps = self.steps.copy()
        for free, duration in zip(self.free_durations, durations):
            steps[free.first : free.first + free.count] = duration / free.count
        return steps

    @property
    def nominal_durations(self) -> np.ndarray:
        """(free phases,) the free phases' durations at the nominal steps (the warm start's)."""
        return np.array([self.steps[f.first : f.first + f.count].sum() for f in self.free_durations])

    @cached_property
    def step_sensitivity(self) -> np.ndarray:
        """(N, free intervals) d h_k / d (free step j): 1 where interval k is the j-th free interval, else 0.
        Built once (the Jacobian and the cost gradient read it at every evaluation); read-only."""
        sensitivity = np.zeros((len(self.steps), len(self.free_intervals)))
        sensitivity[self.free_intervals, np.arange(len(self.free_intervals))] = 1.0
        sensitivity.flags.writeable = False
        return sensitivity

    def phase_durations(self, steps: np.ndarray) -> np.ndarray:
        """(phases,) each phase's duration, s, given the intervals' steps."""
        return np.array([steps[first : first + count].sum() for first, count in self.phase_intervals])

    @property
    def points(self) -> tuple[str, ...]:
        """The robot's contact points, then the clearance points: every point kept above the ground."""
        return self.robot.contact_points + self.clearance_points

    @property
    def point_heights(self) -> np.ndarray:
        """(len(points),) m, how high each point keeps above the ground when it is not in contact."""
        return np.array((0.0,) * len(self.robot.contact_points) + tuple(self.clearance_heights))

    def in_contact(self) -> np.ndarray:
        """(N+1, P) bool: point j (:attr:`points` order) in contact at node k."""
        return np.array([[p in active for p in self.points] for active in self.schedule], dtype=bool)


@takes_representation
def build_problem(
    robot: Robot,
    representation: str | Representation,
    phases: Sequence[Phase],
    *,
    h: float,
    target: Target = Target(),
    costs: Costs = Costs(),
    formulation: Formulation = Formulation(),
    name: str = "custom",
    start_q: np.ndarray | None = None,
    force_rate: float | None = None,
    hint: HintSpec | None = None,
    success: SuccessSpec = SuccessSpec(),
    body_clearance: bool | Sequence[str] = False,
    terrain: Terrain = FLAT,
    upside_down_phase: int | None = None,
    flip_tilt: float | None = None,
    total_duration: tuple[float, float] | None = None,
    limit_share: float = 1.0,
) -> Problem:
    """A problem from a phase list at step ``h`` (s): start at the stance pose (or ``start_q``), end at
    the ``target`` pose (:class:`~lietraj.formulation.Target`), with the cost's weights ``costs`` and the
    rows written in the ``formulation``'s forms.

    Each phase of duration d gets d / h intervals (a whole number; h: the phase's own step if it has
    one, else the problem's ``h``); node k < N takes the
    contacts of the phase holding interval k, the last node those of the last phase.
    ``force_rate`` (N per node of step h) bounds each force component's change between nodes.
    ``hint`` turns the warm start's base over one phase; ``success`` adds to task
    success (a full turn, the base upside down). ``body_clearance`` keeps every
    joint origin above the ground, not only the free contact points (a list of joint-name patterns:
    those joints' origins, e.g. ``["*_wrist_*"]``), by the radius of the link capsules they end plus a margin
    (:func:`~lietraj.links.clearance_heights`): on flat ground the links then clear it. ``upside_down_phase``
    adds a row that holds the base upside down (its up axis below the horizon) at that phase's middle
    node: what makes a flip a flip for the NLP. ``flip_tilt`` (rad, with ``success.flip_axis``) holds the
    base's axis along the flip axis within that angle of it at every node: the turn stays about that
    axis (a pitch flip for a back-flip). A phase's duration may be a range (:class:`Phase`): the NLP
    then chooses it; ``total_duration`` (lower, upper) s bounds the sum of all phases' durations.
    ``limit_share`` (0 < s <= 1) keeps each joint's torque and speed within that share of its limit.
    ``terrain`` is the ground; the contact points
    in contact at the first and last node must lie on it at the start and target poses
    (:func:`check_stance`). A task file left without a key gets these defaults (:mod:`lietraj.tasks`).
    """
    rep = get_representation(representation) if isinstance(representation, str) else representation
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"time step h must be positive, got {h}")
    if not isinstance(phases, Sequence) or not all(isinstance(phase, Phase) for phase in phases):
        raise TypeError(f"phases must be a list of Phase (the step is the keyword h=), got {phases!r}")
    if not phases:
        raise ValueError("a problem needs at least one phase")
    for i, phase in enumerate(phases):
        check_duration(phase, i)
        step = phase.step(h)
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"phase {i} has a non-positive step h = {step}")
        steps = phase.duration / step if phase.duration_range is None else 0.0
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(f"phase {i} lasts {phase.duration:g} s, not a whole number of steps h = {step:g} s")
        unknown = [g for g in phase.contacts if g not in robot.contact_groups]
        if unknown:
            raise ValueError(
                f"phase {i}: unknown contact group(s) {unknown} for robot {robot.name!r}; "
                f"known: {', '.join(robot.contact_groups)}"
            )
        repeated = sorted({g for g in phase.contacts if phase.contacts.count(g) > 1})
        if repeated:
            raise ValueError(f"phase {i} lists contact group(s) {repeated} more than once (a typo for another group?)")
    counts = phase_nodes(phases, h)
    schedule: list[tuple[str, ...]] = []
    steps: list[float] = []
    intervals, free = [], []
    for i, (phase, count) in enumerate(zip(phases, counts)):
        points = tuple(p for g in phase.contacts for p in robot.contact_groups[g])
        intervals.append((len(steps), count))
        if phase.duration_range is not None:
            free.append(FreeDuration(i, len(steps), count, *phase.duration_range))
        schedule += [points] * count
        steps += [phase.step(h) if phase.duration_range is None else phase.nominal_duration / count] * count
    schedule.append(schedule[-1])
    total = check_total_duration(total_duration, phases)
    start = np.array(robot.stance_q if start_q is None else start_q, dtype=float)
    target_q = start.copy()
    target_q[:3] += np.asarray(target.displacement, dtype=float)
    if target.rotation is not None:
        target_q[3:7] = pin.Quaternion(np.asarray(target.rotation) @ pin.Quaternion(start[3:7]).toRotationMatrix()).coeffs()
    check_configuration(robot, start, "start")
    check_configuration(robot, target_q, "target")
    def phase_span(index: int, what: str) -> tuple[int, int]:
        if not 0 <= index < len(phases):
            raise ValueError(f"{what} phase {index} does not exist (phases 0..{len(phases) - 1})")
        first = sum(counts[:index])
        return first, first + counts[index]

    orientation = None
    if hint is not None:
        first, last = phase_span(hint.phase, "orientation hint")
        axis = np.asarray(hint.axis, dtype=float)
        orientation = OrientationHint(first, last, tuple(float(a) for a in axis / np.linalg.norm(axis)), float(hint.angle), hint.ramp)
    flip = None if success.flip_axis is None else np.asarray(success.flip_axis, dtype=float) / np.linalg.norm(success.flip_axis)
    clearance = () if not body_clearance else robot.joint_origin_points(None if body_clearance is True else body_clearance)
    inverted = None if success.inverted_phase is None else phase_span(success.inverted_phase, "inverted")
    plane = None
    if flip_tilt is not None:
        if flip is None:
            raise ValueError("flip_tilt needs a flip axis (success.flip_axis) to hold the turn about")
        if not 0.0 < flip_tilt < 0.5 * np.pi:
            raise ValueError(f"flip_tilt must lie strictly between 0 and pi/2 rad, got {flip_tilt}")
        plane = (tuple(float(a) for a in flip), float(flip_tilt))
    upside_down = () if upside_down_phase is None else (sum(phase_span(upside_down_phase, "upside-down")) // 2,)
    for what, q, points in (("start", start, schedule[0]), ("target", target_q, schedule[-1])):
        check_stance(robot, terrain, q, points, what)
    return Problem(name, robot, rep, float(h), schedule, start, target_q, costs, formulation, force_rate, orientation, flip,
                   clearance_points=clearance, inverted_nodes=inverted, terrain=terrain, upside_down_nodes=upside_down,
                   steps=np.array(steps), flip_plane=plane, phase_intervals=tuple(intervals), free_durations=tuple(free),
                   total_duration=total, clearance_heights=clearance_heights(robot, clearance), limit_share=float(limit_share))
