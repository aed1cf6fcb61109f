"""What a trajectory-optimisation problem is: robot, representation, schedule, boundaries, weights.

A :class:`Problem` is its options (:class:`~lietraj.problem_spec.ProblemSpec`) on a robot's nodes. It is
constant; its transcription's layout is :mod:`lietraj.layout`, and everything an evaluation writes into
lives in the transcription's workspace (:mod:`lietraj.workspace`). Interval k (node k to k + 1) lasts
``steps[k]``: the step of the phase holding it (a phase's own, else the problem's h); ``schedule[k]`` is
the tuple of contact-point frames in contact at node k.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pinocchio as pin

from .formulation import (CONTACT_ROW_FORMS, DYNAMICS_FORMS, FORCE_BOUND_FORMS, FORCE_NORM_SMOOTHING, FRICTION_CONE_SCALE,  # noqa: F401 (lietraj.problem's names)
                          INDEPENDENT_ROWS_FROM_NODES, INTEGRATION_FORMS, WARM_START_CONTACTS, Costs, Formulation, Target,
                          resolve_contact_rows)
from .flip import flip_clearance
from .links import clearance_heights
from .phases import FreeDuration, Phase, node_steps, phase_nodes
from .problem_spec import HintSpec, ProblemSpec, SuccessSpec  # noqa: F401 (lietraj.problem's names)
from .representations import Representation, get_representation, takes_representation
from .boundary_checks import check_configuration, check_stance
from .robots import Robot

FORCE_LIMIT_IN_WEIGHTS = 1.5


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


@dataclass(frozen=True)
class Problem(ProblemSpec):
    """One problem: its options (:class:`ProblemSpec`), its robot and representation, and what the options
    mean on its nodes. Made by :func:`build_problem`.

    ``schedule[k]`` is the tuple of contact-point frames in contact at node k; ``steps`` (N,) is each
    interval's step (s): h, or its phase's own step; for a phase whose duration is a decision
    (``free_durations``), its nominal step (the warm start's), the step at a decision vector being
    :meth:`steps_at` its durations. ``phase_intervals`` (first, count) places each phase's intervals.
    ``start_q`` and ``target_q`` are (nq,) Pinocchio configurations; the cost's joint posture is the
    robot's stance. ``orientation_hint`` is the ``hint`` on its nodes; ``flip_axis`` the unit
    ``success.flip_axis``; ``clearance_points`` are frames that never touch the ground and stay above it at
    every node, each ``clearance_heights`` (m) above it (from ``body_clearance``); ``mu`` is
    the ground's friction coefficient; ``inverted_nodes`` (first, last) is where task success asks for the
    base upside down; at ``upside_down_nodes`` a constraint row holds the base's up axis below the horizon
    (:mod:`lietraj.constraints.upside_down`); ``flip_plane`` (axis, tilt) holds the base's axis along the
    flip axis within ``tilt`` (rad) of it at every node.
    """

    robot: Robot
    representation: Representation
    schedule: list[tuple[str, ...]]
    steps: np.ndarray
    phase_intervals: tuple[tuple[int, int], ...]
    free_durations: tuple[FreeDuration, ...]
    start_q: np.ndarray
    target_q: np.ndarray
    orientation_hint: OrientationHint | None
    flip_axis: np.ndarray | None
    clearance_points: tuple[str, ...]
    clearance_heights: tuple[float, ...]
    inverted_nodes: tuple[int, int] | None
    upside_down_nodes: tuple[int, ...]
    flip_plane: tuple[tuple[float, float, float], float] | None

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.clearance_heights) != len(self.clearance_points):
            raise ValueError(f"clearance_heights must hold one height per clearance point ({len(self.clearance_points)}), "
                             f"got {len(self.clearance_heights)}")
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
    def friction_scale(self) -> float:
        """What the friction rows multiply mu by: the pyramid's (:data:`~lietraj.formulation.FRICTION_CONE_SCALE`)
        times ``friction_share``."""
        return FRICTION_CONE_SCALE[self.formulation.friction_cone] * self.friction_share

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
def build_problem(robot: Robot, representation: str | Representation, phases: Sequence[Phase], *, h: float,
                  start_q: np.ndarray | None = None, **options: Any) -> Problem:
    """A problem from a phase list at step ``h`` (s): start at the stance pose (or ``start_q``), end at
    the ``target`` pose; ``options`` are :class:`ProblemSpec`'s (their meanings and defaults there).

    Each phase of duration d gets d / h intervals (a whole number; h: the phase's own step if it has
    one, else the problem's ``h``); node k < N takes the contacts of the phase holding interval k, the
    last node those of the last phase. The contact points in contact at the first and last node must lie
    on the ``terrain`` at the start and target poses (:func:`check_stance`).
    """
    return problem_of(robot, representation, ProblemSpec(phases=phases, h=h, **options), start_q)


build_problem.__signature__ = inspect.signature(build_problem).replace(parameters=[  # type: ignore[attr-defined]
    *(p for p in inspect.signature(build_problem).parameters.values() if p.kind is not p.VAR_KEYWORD),
    *(inspect.Parameter(field.name, inspect.Parameter.KEYWORD_ONLY, default=field.default, annotation=field.type)
      for field in dataclasses.fields(ProblemSpec) if field.name not in ("phases", "h"))])  # help() and an IDE show every option


def problem_of(robot: Robot, representation: str | Representation, spec: ProblemSpec, start_q: np.ndarray | None = None) -> Problem:
    """The problem of ``spec`` for ``robot`` in ``representation`` (:func:`build_problem`, from a spec)."""
    rep = get_representation(representation) if isinstance(representation, str) else representation
    check_phases(robot, spec)
    counts = phase_nodes(list(spec.phases), spec.h)
    start, target_q = boundary_poses(robot, spec.target, start_q)
    schedule, steps, intervals, free = node_schedule(robot, spec, counts)
    for what, q, points in (("start", start, schedule[0]), ("target", target_q, schedule[-1])):
        check_stance(robot, spec.terrain, q, points, what)
    clearance = clearance_points(robot, spec.body_clearance)
    return Problem(**spec.options(), robot=robot, representation=rep, schedule=schedule, start_q=start, target_q=target_q,
                   clearance_points=clearance, clearance_heights=clearance_heights(robot, clearance, spec.clearance_margin),
                   steps=np.array(steps), phase_intervals=intervals, free_durations=free, **node_options(spec, counts))


def check_phases(robot: Robot, spec: ProblemSpec) -> None:
    """ValueError unless each fixed duration is a whole number of its phase's steps and each phase names
    the robot's contact groups (or single contact points), each point once."""
    for i, phase in enumerate(spec.phases):
        step = phase.step(spec.h)
        steps = phase.duration / step if phase.duration_range is None else 0.0
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(f"phase {i} lasts {phase.duration:g} s, not a whole number of steps h = {step:g} s")
        unknown = [g for g in phase.contacts if g not in robot.contact_groups and g not in robot.contact_points]
        if unknown:
            raise ValueError(
                f"phase {i}: unknown contact group(s) {unknown} for robot {robot.name!r}; "
                f"known: {', '.join(robot.contact_groups)} (or a contact point's name)"
            )
        points = [p for g in phase.contacts for p in robot.points_of(g)]
        repeated = sorted({g for g in phase.contacts if phase.contacts.count(g) > 1}) or sorted({p for p in points if points.count(p) > 1})
        if repeated:
            raise ValueError(f"phase {i} lists contact group(s) or point(s) {repeated} more than once (a typo for another group?)")


def boundary_poses(robot: Robot, target: Target, start_q: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(start, target) configurations: the stance (or ``start_q``), and it moved and turned by ``target``; checked."""
    start = np.array(robot.stance_q if start_q is None else start_q, dtype=float)
    target_q = start.copy()
    target_q[:3] += np.asarray(target.displacement, dtype=float)
    if target.rotation is not None:
        target_q[3:7] = pin.Quaternion(np.asarray(target.rotation) @ pin.Quaternion(start[3:7]).toRotationMatrix()).coeffs()
    check_configuration(robot, start, "start")
    check_configuration(robot, target_q, "target")
    return start, target_q


def node_schedule(robot: Robot, spec: ProblemSpec, counts: list[int]) -> tuple[list[tuple[str, ...]], list[float],
                                                                                tuple[tuple[int, int], ...], tuple[FreeDuration, ...]]:
    """The phases on the nodes: each node's contact points, each interval's step, each phase's (first
    interval, count), and the phases whose duration is a decision."""
    schedule: list[tuple[str, ...]] = []
    steps: list[float] = []
    intervals, free = [], []
    for i, (phase, count) in enumerate(zip(spec.phases, counts)):
        intervals.append((len(steps), count))
        if phase.duration_range is not None:
            free.append(FreeDuration(i, len(steps), count, *phase.duration_range))
        schedule += [tuple(p for g in phase.contacts for p in robot.points_of(g))] * count
        steps += [phase.step(spec.h) if phase.duration_range is None else phase.nominal_duration / count] * count
    schedule.append(schedule[-1])
    return schedule, steps, tuple(intervals), tuple(free)


def clearance_points(robot: Robot, body_clearance: bool | tuple[str, ...] | None) -> tuple[str, ...]:
    """The joint origins ``body_clearance`` keeps above the ground (None: a flip's, :func:`~lietraj.flip.flip_clearance`)."""
    if body_clearance is None:
        body_clearance = flip_clearance(robot)
    return () if not body_clearance else robot.joint_origin_points(None if body_clearance is True else body_clearance)


def node_options(spec: ProblemSpec, counts: list[int]) -> dict[str, Any]:
    """The options that name a phase, on its nodes, and the flip's axis (unit) and plane: :class:`Problem`'s
    ``orientation_hint``, ``flip_axis``, ``inverted_nodes``, ``upside_down_nodes`` and ``flip_plane``."""
    hint, success = spec.hint, spec.success
    orientation = None
    if hint is not None:
        axis = np.asarray(hint.axis, dtype=float)
        unit = tuple(float(a) for a in axis / np.linalg.norm(axis))
        orientation = OrientationHint(*phase_span(counts, hint.phase), unit, float(hint.angle), hint.ramp)
    flip = None if success.flip_axis is None else np.asarray(success.flip_axis, dtype=float) / np.linalg.norm(success.flip_axis)
    return dict(orientation_hint=orientation, flip_axis=flip,
                inverted_nodes=None if success.inverted_phase is None else phase_span(counts, success.inverted_phase),
                upside_down_nodes=() if spec.upside_down_phase is None else (sum(phase_span(counts, spec.upside_down_phase)) // 2,),
                flip_plane=None if spec.flip_tilt is None else (tuple(float(a) for a in flip), float(spec.flip_tilt)))


def phase_span(counts: list[int], index: int) -> tuple[int, int]:
    """(first, last) node of phase ``index``, given each phase's interval count: its nodes to the next phase's first."""
    first = sum(counts[:index])
    return first, first + counts[index]
