"""A flip as one table: ``[flip]`` in a task file -> the keys and steps per phase of a flip that verifies.

``[flip]`` names the flight phase, the axis (``"pitch"``, ``"roll"`` or a vector, world frame) and the
signed turns. :func:`flip_keys` gives the task file's keys that make the flip (the upside-down row, the
flip plane, the success check, the warm start's turn, the cost, the contact rows), each used only where
the file leaves the key out, and :func:`flip_clearance` the joints kept above the ground; :func:`read_lead` the
lead (the feet the turn lifts leaving first, by default :data:`LEAD` before the others);
:func:`split_phases` gives every phase without its own ``h`` its steps: fine in the flight, finer near
take-off and touch-down, the task's ``h`` (default :data:`FAR_STEP`) further out, splitting a phase where
its step changes. The defaults are the three verified flips' (docs/guide/task-files.md, ``[flip]``, says
why); a robot with flat feet (the G1, :func:`has_flat_feet`) and a flip about the roll axis (a side flip) get
:data:`EVEN_STEPS` and :data:`EVEN_STEPS_TASK_DEFAULTS` instead (:func:`takes_even_steps`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sized
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .phases import Phase
from .robots import Robot

_FLIP_KEYS = {"phase", "axis", "turns", "flight_step", "around_steps", "lead"}
AXES = {"pitch": (0.0, 1.0, 0.0), "roll": (1.0, 0.0, 0.0)}
#: s: the flight's step, the steps' bands ([seconds, step] outward from take-off and touch-down), the task's h.
FLIGHT_STEP = 0.0125
AROUND_STEPS = ((0.3, 0.025),)
FAR_STEP = 0.05
#: The top-level keys a flip sets where the file does not (the index keys are filled in by :func:`flip_keys`).
TASK_DEFAULTS = {"flip_tilt": 0.26, "w_a": 1e-6, "contact_rows": "independent"}
#: A flip of a robot with flat feet (:func:`has_flat_feet`), or about the roll axis (:func:`takes_even_steps`): its
#: flight step and bands, one step of 0.02 s over the flight and 0.3 s on either side, so that the step does not
#: change at the take-off or touch-down, and the warm start's base turning at the hint's rate. With them the G1's
#: back, front and side flips verify in 106 to 185 iterations at seeds 0, 1, 2, the Go2's side flip in 34 to 36 and
#: the Solo-12's in 60 to 86; with the defaults above the G1 front and side flips fail ``com_acceleration`` at the
#: take-off, where the step halves, and so does the Go2 side flip, by under 1 %. The same change leaves the Solo-12
#: back-flip unconverged at 200 iterations, so pitch flips on point feet keep the defaults above
#: (docs/verification.md, "The flip matrix").
EVEN_STEPS = (0.02, ((0.3, 0.02),))
EVEN_STEPS_TASK_DEFAULTS = {"warm_start_flight": "turning"}
#: A flip with a ``lead`` (the leading feet off first, :func:`lead_phases`): the keys that make it run in MuJoCo, each
#: measured on the Go2 back-flip (docs/simulation.md, "A Go2 back-flip that runs"): the feet leave at rest (with the
#: free take-off the spin MuJoCo gives falls short), every force in the Coulomb cone, a little posture cost and the
#: links 3 cm clear (at 2 cm the hind knees met the ground after the landing); the forces within 0.75 of the friction
#: coefficient, so that the plan holds on a ground of 0.7 where it has 0.9 (the perturbed trials'), measured on the
#: Go2's flips (docs/simulation.md, "Forces within a share of the friction"): their perturbed trials went from 0 of 10
#: to 13 of 20 (back), 17 to 19 of 20 (side), and the front flip ran only with it.
LEAD_TASK_DEFAULTS = {"take_off": "at_rest", "friction_cone": "inscribed", "w_q": 1e-3, "clearance_margin": 0.03,
                      "friction_share": 0.75}
#: A ``lead`` on flat feet (:func:`has_flat_feet`; the G1's back-flip, its toes off first): its flight step and keys,
#: each measured on the G1 back-flip (docs/simulation.md, "The G1 back-flip runs"). With them it verifies and runs in
#: MuJoCo at seeds 0, 1 and 2 (184, 296 and 247 iterations). With 0.02 s in the flight the converged plans turned
#: partly on the flight's discretisation (the verifier's angular momentum up to 0.52 rad/s against 0.2) or fell at
#: the landing; at 0.01 s with the independent contact rows the solve did not converge in 400 iterations; the
#: balance controller ran plans that ``auto``'s LQR with the landing handover did not. The forces keep the whole
#: friction coefficient: within 0.75 of it the G1 back-flip failed ``com_acceleration`` (2.06 against 2.0) and a foot
#: touched down 20 ms early in MuJoCo.
FLAT_FEET_LEAD_FLIGHT_STEP = 0.01
FLAT_FEET_LEAD_TASK_DEFAULTS = {"controller": "balance", "contact_rows": "all", "w_q": 3e-3, "max_iter": 400, "friction_share": 1.0}
#: s: the lead a ``[flip]`` gets where it leaves the key out (``lead = false``: none), at least this, in whole steps
#: before the flight: 0.15 s on a pitch flip's 0.025 s steps, 0.16 s on the even 0.02 s ones. Measured on the flip
#: matrix (docs/verification.md, "The flip matrix"): with it 19 of its 45 plans verify and run in MuJoCo, without it
#: none runs (the free take-off's spin falls short in MuJoCo).
LEAD = 0.15
#: m: how far along the turn's motion a point must lie from the centre of mass for ``lead`` to place it.
LEAD_ARM = 0.02


@dataclass(frozen=True)
class Flip:
    """One turn (``turns`` +-1, by the right-hand rule) about the world ``axis`` (unit) over the flight
    phase ``phase`` (an index of the file's phases), with the step ``flight_step`` in it and the
    ``around_steps`` bands (seconds, step) on either side; ``even_steps``: the defaults were
    :data:`EVEN_STEPS` and :data:`EVEN_STEPS_TASK_DEFAULTS` (:func:`takes_even_steps`); ``lead`` (s, None: none):
    the leading contact points leave that long before the others (:func:`read_lead`, :func:`lead_phases`); ``flat_feet``: the robot's
    (:func:`has_flat_feet`)."""

    phase: int
    axis: tuple[float, float, float]
    turns: int
    flight_step: float = FLIGHT_STEP
    around_steps: tuple[tuple[float, float], ...] = AROUND_STEPS
    even_steps: bool = False
    lead: float | None = None
    flat_feet: bool = False

    @property
    def angle(self) -> float:
        """The turn, rad."""
        return 2.0 * math.pi * self.turns


def has_flat_feet(contact_groups: Mapping[str, Sized]) -> bool:
    """Whether a robot's feet are flat: a contact group of more than one point (the G1's four-corner feet)."""
    return any(len(points) > 1 for points in contact_groups.values())


def takes_even_steps(axis: tuple[float, float, float], flat_feet: bool) -> bool:
    """Whether a flip about ``axis`` (unit, world) gets :data:`EVEN_STEPS`: a robot with flat feet, or an axis nearer
    the roll axis (x) than the pitch axis (y)."""
    return flat_feet or abs(axis[0]) > abs(axis[1])


def read_flip_table(table: object, phases: list[Phase], robot: Robot, h: float, fail: Callable[[str], None], check_keys: Callable,
                    number: Callable) -> Flip:
    """The ``[flip]`` table, checked against the file's phases and the ``robot``, its lead (:func:`read_lead`) and its
    step defaults by the robot's feet (:func:`has_flat_feet`) and the axis (:func:`takes_even_steps`); ``h``: the
    task's step; errors go through ``fail`` (one line each)."""
    if not isinstance(table, dict):
        fail("flip must be a table ([flip])")
    check_keys(table, _FLIP_KEYS, ("axis", "turns"), "flip: ")
    flights = [i for i, phase in enumerate(phases) if not phase.contacts]
    if "phase" in table:
        index = table["phase"]
        if isinstance(index, bool) or not isinstance(index, int) or index not in flights:
            fail(f"flip.phase must be the index of a flight phase (contacts = []): {flights}, got {index!r}")
    elif not flights:
        fail("flip needs a flight phase (contacts = [])")
    elif len(flights) > 1:
        fail(f"flip.phase: give the flight phase's index; the phases have {len(flights)} flights {flights}")
    else:
        index = flights[0]
    axis = table["axis"]
    if isinstance(axis, str):
        if axis not in AXES:
            fail(f"flip.axis must be \"pitch\", \"roll\" or a vector [x, y, z], got {axis!r}")
        axis = AXES[axis]
    elif isinstance(axis, list) and len(axis) == 3:
        axis = tuple(number(a, "flip.axis") for a in axis)
        norm = math.sqrt(sum(a * a for a in axis))
        if not norm > 1e-9:
            fail("flip.axis must not be zero")
        axis = tuple(a / norm for a in axis)
        if abs(axis[2]) > math.sqrt(0.5):
            fail(f"flip.axis {list(table['axis'])} is within 45 degrees of the vertical: a half turn about it does not turn the base upside down")
    else:
        fail(f"flip.axis must be \"pitch\", \"roll\" or a vector [x, y, z], got {axis!r}")
    turns = table["turns"]
    if turns not in (1, -1) or isinstance(turns, bool):
        fail(f"flip.turns must be 1 or -1 (one turn, its sign by the right-hand rule about the axis), got {turns!r}")
    flat_feet = has_flat_feet(robot.contact_groups)
    even = takes_even_steps(axis, flat_feet)
    default_flight, default_around = EVEN_STEPS if even else (FLIGHT_STEP, AROUND_STEPS)
    around = table.get("around_steps", [list(band) for band in default_around])
    if not isinstance(around, list) or not all(isinstance(band, list) and len(band) == 2 for band in around):
        fail(f"flip.around_steps must be a list of [seconds, step] pairs, got {around!r}")
    around = tuple((number(s, "flip.around_steps", positive=True), number(step, "flip.around_steps", positive=True)) for s, step in around)
    flip = Flip(index, axis, int(turns), default_flight, around, even, None, flat_feet)
    lead = read_lead(table, phases, flip, robot, h, fail, number)
    if lead is not None and flat_feet:
        default_flight = FLAT_FEET_LEAD_FLIGHT_STEP
    flight_step = number(table.get("flight_step", default_flight), "flip.flight_step", positive=True)
    return dataclasses.replace(flip, flight_step=flight_step, lead=lead)


class _NoLead(Exception):
    """The default lead does not fit the task."""


def _no_lead(message: str) -> None:
    raise _NoLead(message)


def read_lead(table: dict, phases: list[Phase], flip: Flip, robot: Robot, h: float, fail: Callable[[str], None],
              number: Callable) -> float | None:
    """The flip's lead (s): the file's, checked through ``fail`` (``false``: none); without the key the
    fewest whole steps before the flight (the stance's own ``h``, else the first band's of ``flip.around_steps``, else
    ``h``) that last :data:`LEAD` or more, or none where the task cannot take it (:func:`check_lead`)."""
    if "lead" in table:
        if table["lead"] is False:
            return None
        if isinstance(table["lead"], bool):
            fail("flip.lead must be a number of seconds, or false for none")
        lead = number(table["lead"], "flip.lead", positive=True)
        check_lead(lead, phases, flip, robot, fail)
        return lead
    stance_h = phases[flip.phase - 1].h if flip.phase else None
    step = stance_h or (flip.around_steps[0][1] if flip.around_steps else h)
    lead = round(math.ceil(LEAD / step - 1e-9) * step, 12)
    try:
        check_lead(lead, phases, flip, robot, _no_lead)
    except _NoLead:
        return None
    return lead


def check_lead(lead: float, phases: list[Phase], flip: Flip, robot: Robot, fail: Callable[[str], None]) -> None:
    """Fail unless a stance of a fixed duration longer than ``lead`` comes just before the flight, the lead ends on
    one of its steps (:func:`check_lead_steps`) and its points lie on both sides of the turn (:func:`trailing_points`)."""
    index = flip.phase
    if index == 0 or not phases[index - 1].contacts:
        fail("flip.lead needs a stance phase just before the flight")
    if not (phases[index - 1].duration_range is None and phases[index - 1].duration > lead):
        fail(f"flip.lead = {lead:g} s must be shorter than the fixed duration of the stance before the flight (phases[{index - 1}])")
    if phases[index - 1].h is None:
        check_lead_steps(lead, flip.around_steps, fail)
    trailing_points(phases[index - 1], flip, robot, fail)


def check_lead_steps(lead: float, around: tuple[tuple[float, float], ...], fail: Callable[[str], None]) -> None:
    """Fail unless the lead ends on a step of the band of ``around`` it ends in, naming the nearest leads that do."""
    start = 0.0
    for seconds, step in around:
        if lead <= start + seconds + 1e-9:
            count = (lead - start) / step
            if abs(count - round(count)) > 1e-6 * max(1.0, count):
                near = sorted({round(start + math.floor(count) * step, 12), round(start + math.ceil(count) * step, 12)} - {0.0})
                fail(f"flip.lead = {lead:g} s is not a whole number of the {step:g} s steps before the flight "
                     f"(flip.around_steps): use {' or '.join(f'{n:g}' for n in near)}")
            return
        start += seconds


def flip_keys(flip: Flip, raw: dict) -> dict:
    """The task file's top-level keys with the flip's where the file leaves them out (indices: the file's phases)."""
    success = raw.get("success", {})
    if isinstance(success, dict) and "flip_axis" not in success:
        success = {**success, "flip_axis": list(flip.axis)}
    generated = {**TASK_DEFAULTS, **(EVEN_STEPS_TASK_DEFAULTS if flip.even_steps else {}),
                 **(LEAD_TASK_DEFAULTS if flip.lead else {}), **(FLAT_FEET_LEAD_TASK_DEFAULTS if flip.lead and flip.flat_feet else {}),
                 "upside_down_phase": flip.phase,
                 "orientation_hint": {"phase": flip.phase, "axis": list(flip.axis), "angle": flip.angle}}
    return {**generated, **raw, "success": success}


def flip_clearance(robot: Robot) -> tuple[str, ...]:
    """The joints whose origins a flip keeps above the ground where the file sets no ``body_clearance``: the
    base's and every joint but those of a leg that ends in a flat foot (a contact group of more than one
    point), whose corners' own rows keep it up."""
    model = robot.model
    flat_feet = [model.frames[model.getFrameId(point)].parentJoint for points in robot.contact_groups.values() if len(points) > 1
                 for point in points]
    return tuple(model.names[j] for j in range(1, model.njoints)
                 if j == 1 or not any(foot in model.subtrees[j] for foot in flat_feet))


def split_phases(phases: list[Phase], flip: Flip, h: float, fail: Callable[[str], None],
                 file_phases: list[int] | None = None) -> tuple[list[Phase], list[list[int]]]:
    """The phases with the flip's steps, and for each of them the indices of its pieces; ``file_phases``: the file's
    index of each phase, for the errors (default: the same index).

    A phase with its own ``h`` keeps it; the flight gets ``flight_step``; another phase gets, over each
    part of it at a distance in time from the flight within a band of ``around_steps``, that band's step,
    and ``h`` beyond the last band, split where the step changes. A phase whose duration is a range is not
    split: it gets the step of the band at its edge nearest the flight."""
    starts = [0.0]
    for phase in phases:
        starts.append(starts[-1] + phase.nominal_duration)
    take_off, touch_down = starts[flip.phase], starts[flip.phase + 1]
    edges = [0.0]
    for seconds, _ in flip.around_steps:
        edges.append(edges[-1] + seconds)
    bands = [(edges[b], edges[b + 1], step) for b, (_, step) in enumerate(flip.around_steps)] + [(edges[-1], math.inf, h)]
    split: list[Phase] = []
    pieces: list[list[int]] = []
    for i, phase in enumerate(phases):
        if phase.h is not None or i == flip.phase:
            pieces.append([len(split)])
            split.append(phase if phase.h is not None else Phase(phase.contacts, phase.duration, flip.flight_step))
            continue
        before = i < flip.phase
        near, far = (take_off - starts[i + 1], take_off - starts[i]) if before else (starts[i] - touch_down, starts[i + 1] - touch_down)
        if phase.duration_range is not None:
            pieces.append([len(split)])
            split.append(Phase(phase.contacts, phase.duration, next(step for _, end, step in bands if near < end)))
            continue
        parts = []
        for low, high, step in bands:
            length = min(far, high) - max(near, low)
            if length > 1e-9:
                count = length / step
                if abs(count - round(count)) > 1e-6 * max(1.0, count):
                    fail(f"phases[{i if file_phases is None else file_phases[i]}]: its {length:g} s from {max(near, low):g} to {min(far, high):g} s {'before' if before else 'after'} "
                         f"the flight take [flip]'s step {step:g} s, not a whole number of steps: change its duration or give it its own h")
                parts.append(Phase(phase.contacts, round(round(count) * step, 12), step))
        parts = parts[::-1] if before else parts
        pieces.append(list(range(len(split), len(split) + len(parts))))
        split += parts
    return split, pieces


def trailing_points(stance: Phase, flip: Flip, robot: Robot, fail: Callable[[str], None]) -> tuple[str, ...]:
    """The contact groups and points of ``stance`` that a lead keeps down, the rest leading.

    At the stance pose, a point that the turn would lift (the vertical part of turns * axis x r > 0, r from the
    centre of mass to the point) leads and leaves first: a back-flip's front feet, a front flip's hind feet, and
    for a biped's pitch flip each flat foot's toes (a back-flip) or heel (a front flip), the rest of the foot
    staying down as single points (:meth:`~lietraj.robots.Robot.points_of`). A group whose points all trail stays
    a group. Every point must lie at least :data:`LEAD_ARM` from the centre of mass along that motion."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.stance_q)
    com = pin.centerOfMass(model, data, robot.stance_q)
    turn = flip.turns * np.asarray(flip.axis)
    try:
        groups = {group: robot.points_of(group) for group in stance.contacts}
    except ValueError as error:  # a name the robot lacks
        fail(f"flip.lead: {error}")
    rise = {p: float(np.cross(turn, data.oMf[robot.frame_id(p)].translation - com)[2]) for points in groups.values() for p in points}
    trails = {p: arm <= -LEAD_ARM for p, arm in rise.items()}
    trailing = tuple(name for group, points in groups.items()
                     for name in ((group,) if all(trails[p] for p in points) else tuple(p for p in points if trails[p])))
    if any(abs(arm) < LEAD_ARM for arm in rise.values()) or not trailing or all(trails.values()):
        fail(f"flip.lead: the stance before the flight needs contact points ahead of the centre of mass along the turn and "
             f"behind it, {LEAD_ARM:g} m or more; along the turn they lie at {', '.join(f'{p} {a:+.3f} m' for p, a in rise.items())}")
    return trailing


def lead_phases(phases: list[Phase], flip: Flip, robot: Robot) -> tuple[list[Phase], list[list[int]], Flip]:
    """The phases with the stance before the flight split so that its last ``flip.lead`` seconds hold only its
    trailing contact points (:func:`trailing_points`; :func:`read_lead` checked them), for each of the file's
    phases the indices of its pieces, and the flip on them."""
    stance = phases[flip.phase - 1]
    trailing = trailing_points(stance, flip, robot, _no_lead)
    split = phases[:flip.phase - 1] + [Phase(stance.contacts, round(stance.duration - flip.lead, 12), stance.h),
                                       Phase(trailing, flip.lead, stance.h)] + phases[flip.phase:]
    pieces = [[i] for i in range(flip.phase - 1)] + [[flip.phase - 1, flip.phase]] + [[i + 1] for i in range(flip.phase, len(phases))]
    return split, pieces, dataclasses.replace(flip, phase=flip.phase + 1)
