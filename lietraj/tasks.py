"""Task files: declarative TOML (``problems/*.toml``) -> :class:`~lietraj.problem.Problem`.

A task file holds ``robot`` (a robot's name, or a ``[robot]`` table for a robot
of your own: :mod:`lietraj.robot_spec`), ``h`` (s), an optional ``target_displacement`` (m,
world x y z), at most one of ``target_yaw`` (rad, about the world z),
``target_rpy`` ([roll, pitch, yaw] rad, R = Rz Ry Rx) and ``target_quaternion``
([x, y, z, w]) turning the start's base orientation (world frame) into the
target's, ``w_q``, ``w_a``, optional ``force_rate`` (N per node), ``description``,
``[[phases]]`` with ``contacts`` (group names), ``duration`` (s, or [lower, upper] s: a duration the
solver chooses) and an optional ``h`` (s, the
phase's own step, e.g. a fine one in a flight; default the task's ``h``), an optional
``total_duration`` ([lower, upper] s, the sum of the phases' durations), an optional
``body_clearance`` (true: every joint origin stays above the ground; a list of joint-name
patterns: those joints' origins), an optional
``[orientation_hint]`` (``phase``, ``angle`` rad, optional ``axis`` and ``ramp``) and an
optional ``[success]`` table with ``flip_axis`` (a full turn about it) or
``inverted_phase`` (the base upside down over most of that phase), an optional
``upside_down_phase`` (a constraint: the base upside down at that phase's middle node), an optional
``flip_tilt`` (rad, with ``success.flip_axis``: the base's axis along the flip axis within that angle of
it at every node, so that the turn stays about that axis), an optional ``limit_share`` (the share of each
joint's torque and velocity limit the plan may use, default 1: the rest is a controller's headroom), an
optional ``[flip]`` table (:mod:`lietraj.flip`: a flip's rows, hint, success check, steps and clearance,
where the file sets none; ``h`` then defaults to 0.05), and an
optional ``[terrain]`` table (:mod:`lietraj.terrain`; flat ground without it):
``friction`` (the ground's, default 0.9), ``edge`` (m, the width of a block
edge's smooth band, default 0.02), ``[[terrain.blocks]]`` with ``center`` and
``size`` (m, x y), ``height`` (m; negative: a pit) and an optional ``friction``,
and ``[terrain.height_map]`` with ``file`` (a ``.npy`` or ``.csv`` grid, path
relative to the task file) or inline ``heights`` (rows along x), ``origin``
(m, x y of heights[0][0]) and ``resolution`` (m). The stances at the first and
last node must stand on the terrain. A key left out takes the default of its field of
:class:`~lietraj.formulation.Target`, :class:`~lietraj.formulation.Costs`,
:class:`~lietraj.formulation.Formulation`, :class:`~lietraj.problem.HintSpec` or :func:`~lietraj.problem.build_problem`.

One reader for one file format, so that every key is validated in one place and every error names
the file and the key the same way (the ``[terrain]`` table: :mod:`lietraj.task_terrain`).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import inspect
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pinocchio as pin

from .flip import FAR_STEP, Flip, flip_clearance, flip_keys, read_flip_table, split_phases
from .phases import Phase, phase_nodes, scale_steps
from .formulation import Costs, Formulation, Target
from .problem import HintSpec, Problem, SuccessSpec, build_problem
from .representations import takes_representation
from .robot_spec import RobotSpec, build_robot, read_robot_table
from .robots import JointLimits, load_robot
from .task_terrain import read_terrain_table
from .terrain import FLAT, Terrain

STUDY_TASKS = ("walk", "hopscotch", "big-jump", "handstand", "backflip", "sideflip")

_TOP_KEYS = {"description", "robot", "h", "target_displacement", "w_q", "w_a", "force_rate", "phases", "orientation_hint", "success", "body_clearance", "force_bound", "dynamics", "integration", "contact_rows", "warm_start_contacts", "take_off", "upside_down_phase", "flip_tilt", "joint_limits", "limit_share", "total_duration",
             "target_yaw", "target_rpy", "target_quaternion", "terrain", "flip"}
_REQUIRED = ("robot", "h", "phases")
_PHASE_KEYS = {"contacts", "duration", "h"}
_HINT_KEYS = {"phase", "axis", "angle", "ramp"}
_SUCCESS_KEYS = {"flip_axis", "inverted_phase"}
_LIMIT_KEYS = {"effort", "velocity", "lower", "upper"}
#: The keys that are fields of an option object (:mod:`lietraj.formulation`: a key left out gets the field's default);
#: the defaults of the others, :func:`~lietraj.problem.build_problem`'s.
_FORMULATION_KEYS = tuple(field.name for field in dataclasses.fields(Formulation))
_COST_KEYS = tuple(field.name for field in dataclasses.fields(Costs))
_DEFAULTS = {name: p.default for name, p in inspect.signature(build_problem).parameters.items() if p.default is not p.empty}


def problems_directory() -> Path:
    """Where the study's task files are: shipped inside the package as ``lietraj.problems``."""
    try:
        return Path(str(importlib.resources.files("lietraj.problems")))
    except ModuleNotFoundError:  # running from a source tree that is not installed
        return Path(__file__).resolve().parent.parent / "problems"


def task_path(task: str | Path) -> Path:
    """The file of a study task by name, or ``task`` itself if it is a path to a file."""
    path = Path(task)
    if path.suffix == ".toml" or path.is_file():
        if not path.is_file():
            raise FileNotFoundError(f"no task file {path}")
        return path
    candidate = problems_directory() / f"{task}.toml"
    if not candidate.is_file():
        raise ValueError(f"unknown task {task!r}; study tasks: {', '.join(available_tasks())}, or give a .toml path")
    return candidate


def available_tasks() -> list[str]:
    return sorted(p.stem for p in problems_directory().glob("*.toml"))


@dataclass(frozen=True)
class TaskSpec:
    """A parsed, validated task file."""

    name: str
    path: Path
    description: str
    robot: str | RobotSpec
    h: float
    phases: tuple[Phase, ...]
    target: Target
    costs: Costs
    formulation: Formulation
    force_rate: float | None
    hint: HintSpec | None
    success: SuccessSpec
    body_clearance: bool | tuple[str, ...] | None
    upside_down_phase: int | None
    flip_tilt: float | None
    joint_limits: dict[str, JointLimits] | None
    terrain: Terrain
    total_duration: tuple[float, float] | None
    limit_share: float
    flip: Flip | None = None

    @property
    def robot_name(self) -> str:
        return self.robot if isinstance(self.robot, str) else self.robot.name

    @property
    def n_nodes(self) -> int:
        return sum(phase_nodes(list(self.phases), self.h)) + 1

    @property
    def duration_s(self) -> float:
        """The nominal duration (a free phase's range's middle)."""
        return float(sum(phase.nominal_duration for phase in self.phases))


def read_task(task: str | Path) -> TaskSpec:
    """Parse and validate a task file; errors name the file and the key."""
    path = task_path(task)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from None
    if "flip" in raw:
        raw = {"h": FAR_STEP, **raw}

    def fail(message: str):
        raise ValueError(f"{path}: {message}")

    def check_keys(table: dict, allowed: set[str], required, where: str = "") -> None:
        for key in table:
            if key not in allowed:
                fail(f"{where}unknown key {key!r} (allowed: {', '.join(sorted(allowed))})")
        for key in required:
            if key not in table:
                fail(f"{where}missing key {key!r}")

    check_keys(raw, _TOP_KEYS, _REQUIRED)

    def made(make: Callable[[], Any]) -> Any:
        try:
            return make()
        except ValueError as error:
            fail(str(error))

    def number(value, key, positive=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"{key} must be a number, got {value!r}")
        if positive and not value > 0:
            fail(f"{key} must be positive, got {value}")
        return float(value)

    def range_of(value, key):
        if not isinstance(value, list) or len(value) != 2:
            fail(f"{key} must be a number or a list [lower, upper], got {value!r}")
        return value

    def vector(value, key):
        if not isinstance(value, list) or len(value) != 3:
            fail(f"{key} must be a list of 3 numbers, got {value!r}")
        return tuple(number(v, key) for v in value)

    phases = []
    if not isinstance(raw["phases"], list) or not raw["phases"]:
        fail("phases must be a non-empty list of [[phases]] tables")
    for i, phase in enumerate(raw["phases"]):
        check_keys(phase, _PHASE_KEYS, ("contacts", "duration"), f"phases[{i}]: ")
        if not isinstance(phase["contacts"], list) or not all(isinstance(c, str) for c in phase["contacts"]):
            fail(f"phases[{i}].contacts must be a list of contact group names")
        step = number(phase["h"], f"phases[{i}].h", positive=True) if "h" in phase else None
        duration = phase["duration"]
        if isinstance(duration, list):
            duration = tuple(number(d, f"phases[{i}].duration", positive=True) for d in range_of(duration, f"phases[{i}].duration"))
            if not duration[0] < duration[1]:
                fail(f"phases[{i}].duration: the range's lower bound must be below its upper, got {list(duration)}")
        else:
            duration = number(duration, f"phases[{i}].duration", positive=True)
        phases.append(Phase(tuple(phase["contacts"]), duration, step))
    file_phases, pieces = len(phases), [[i] for i in range(len(phases))]
    flip = None
    if "flip" in raw:
        flip = read_flip_table(raw["flip"], phases, fail, check_keys, number)
        raw = flip_keys(flip, raw)
        phases, pieces = split_phases(phases, flip, number(raw["h"], "h", positive=True), fail)

    def piece(index: int, key: str) -> int:
        """The split phase of the file's phase ``index`` (one piece: a phase [flip] splits cannot be named)."""
        if len(pieces[index]) != 1:
            fail(f"{key} names phase {index}, which [flip] splits where its step changes: give that phase its own h")
        return pieces[index][0]
    total_duration = None
    if "total_duration" in raw:
        total_duration = tuple(number(d, "total_duration") for d in range_of(raw["total_duration"], "total_duration"))

    hint = raw.get("orientation_hint")
    if hint is not None:
        check_keys(hint, _HINT_KEYS, ("phase", "angle"), "orientation_hint: ")
        given = {"axis": vector(hint["axis"], "orientation_hint.axis")} if "axis" in hint else {}
        if "ramp" in hint:
            given["ramp"] = bool(hint["ramp"])
        hint = HintSpec(int(hint["phase"]), number(hint["angle"], "orientation_hint.angle"), **given)
        if not 0 <= hint.phase < file_phases:
            fail(f"orientation_hint.phase {hint.phase} is not a phase index (0..{file_phases - 1})")
        hint = dataclasses.replace(hint, phase=piece(hint.phase, "orientation_hint.phase"))
    success = raw.get("success", {})
    check_keys(success, _SUCCESS_KEYS, (), "success: ")
    flip_axis = vector(success["flip_axis"], "success.flip_axis") if "flip_axis" in success else None
    inverted_phase, upside_down_phase = success.get("inverted_phase"), raw.get("upside_down_phase")
    for key, index in (("success.inverted_phase", inverted_phase), ("upside_down_phase", upside_down_phase)):
        if index is not None and (isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < file_phases):
            fail(f"{key} must be a phase index (0..{file_phases - 1}), got {index!r}")
    inverted_phase, upside_down_phase = (None if index is None else piece(index, key) for key, index in
                                         (("success.inverted_phase", inverted_phase), ("upside_down_phase", upside_down_phase)))
    # None: a flip's, chosen by the robot (load_problem: flip_clearance)
    body_clearance = raw.get("body_clearance", None if flip else _DEFAULTS["body_clearance"])
    if isinstance(body_clearance, list) and body_clearance and all(isinstance(p, str) for p in body_clearance):
        body_clearance = tuple(body_clearance)
    elif body_clearance is not None and not isinstance(body_clearance, bool):
        fail(f"body_clearance must be true, false or a list of joint-name patterns, got {body_clearance!r}")
    force_rate = raw.get("force_rate", _DEFAULTS["force_rate"])
    formulation = made(lambda: Formulation(**{key: raw[key] for key in _FORMULATION_KEYS if key in raw}))
    weights = {key: number(raw[key], key) for key in _COST_KEYS if key in raw}
    costs = made(lambda: Costs(**weights))
    turns = [key for key in ("target_yaw", "target_rpy", "target_quaternion") if key in raw]
    if len(turns) > 1:
        fail(f"give at most one of {', '.join(turns)}")
    quaternion = None
    if "target_yaw" in raw:
        quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, number(raw["target_yaw"], "target_yaw")))
    elif "target_rpy" in raw:
        quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(np.array(vector(raw["target_rpy"], "target_rpy"))))
    elif "target_quaternion" in raw:
        value = raw["target_quaternion"]
        if not isinstance(value, list) or len(value) != 4:
            fail(f"target_quaternion must be a list of 4 numbers [x, y, z, w], got {value!r}")
        coeffs = np.array([number(v, "target_quaternion") for v in value])
        if not np.linalg.norm(coeffs) > 1e-6:
            fail("target_quaternion must not be zero")
        quaternion = pin.Quaternion(coeffs / np.linalg.norm(coeffs))
    displacement = {"displacement": vector(raw["target_displacement"], "target_displacement")} if "target_displacement" in raw else {}
    target = made(lambda: Target(**displacement, rotation=None if quaternion is None else quaternion.toRotationMatrix()))
    robot = raw["robot"]
    if isinstance(robot, dict):
        robot = read_robot_table(robot, path)
    elif not isinstance(robot, str):
        fail(f"robot must be a robot's name or a [robot] table, got {robot!r}")
    joint_limits = raw.get("joint_limits")
    if joint_limits is not None:
        if not isinstance(joint_limits, dict):
            fail("joint_limits must be a table of joint name (or pattern) = { effort = .., velocity = .., lower = .., upper = .. }")
        parsed = {}
        for joint, limits in joint_limits.items():
            if not isinstance(limits, dict):
                fail(f"joint_limits.{joint} must be a table of {', '.join(sorted(_LIMIT_KEYS))}")
            check_keys(limits, _LIMIT_KEYS, (), f"joint_limits.{joint}: ")
            try:
                parsed[joint] = JointLimits(**{k: number(v, f"joint_limits.{joint}.{k}") for k, v in limits.items()})
            except ValueError as error:
                fail(f"joint_limits.{joint}: {error}")
        joint_limits = parsed
    terrain = raw.get("terrain")
    if terrain is not None:
        if not isinstance(terrain, dict):
            fail("terrain must be a table ([terrain])")
        terrain = read_terrain_table(terrain, path, fail, check_keys, number)
    return TaskSpec(
        name=path.stem,
        path=path,
        description=str(raw.get("description", "")),
        robot=robot,
        h=number(raw["h"], "h", positive=True),
        phases=tuple(phases),
        target=target,
        costs=costs,
        formulation=formulation,
        force_rate=None if force_rate is None else number(force_rate, "force_rate", positive=True),
        hint=hint,
        success=SuccessSpec(flip_axis, inverted_phase),
        body_clearance=body_clearance,
        upside_down_phase=upside_down_phase,
        flip_tilt=number(raw["flip_tilt"], "flip_tilt", positive=True) if "flip_tilt" in raw else None,
        joint_limits=joint_limits,
        terrain=FLAT if terrain is None else terrain,
        total_duration=total_duration,
        limit_share=number(raw.get("limit_share", 1.0), "limit_share", positive=True),
        flip=flip,
    )


@takes_representation
def load_problem(task: str | Path, representation: str = "se3", *, stock_limits: bool = False,
                 force_bound: str | None = None, dynamics: str | None = None, integration: str | None = None,
                 take_off: str | None = None, h: float | None = None,
                 free_durations: float | None = None) -> Problem:
    """The problem of a study task (by name, e.g. "backflip") or of your own task file, in a representation.

    ``stock_limits`` ignores the file's ``[joint_limits]`` (the URDF's limits as they are);
    ``force_bound`` replaces the file's form of the force bound, ``dynamics`` its form of
    the node dynamics, ``integration`` its scheme between the nodes, ``take_off`` its form of a contact point's
    take-off (:data:`~lietraj.formulation.TAKE_OFF_FORMS`). ``h`` replaces the file's step and
    scales the phases' own steps alike (the phase durations must be multiples of them); the
    force-rate bound, given per node, is scaled with it, so
    that the bound per second is the file's. ``free_durations`` (a fraction, 0 < f < 1) makes every
    phase of fixed duration d a decision within d (1 -+ f), at the same node count (the phases with a
    range keep theirs).
    """
    spec = read_task(task)
    force_rate, phases = spec.force_rate, list(spec.phases)
    if free_durations is not None:
        if not 0 < free_durations < 1:
            raise ValueError(f"free_durations must be a fraction between 0 and 1, got {free_durations}")
        phases = [phase if phase.duration_range is not None else
                  Phase(phase.contacts, (phase.duration * (1 - free_durations), phase.duration * (1 + free_durations)), phase.h)
                  for phase in phases]
    if h is None:
        h = spec.h
    elif not h > 0:
        raise ValueError(f"the step h must be > 0, got {h}")
    else:
        phases = scale_steps(phases, h / spec.h)
        if force_rate is not None:
            force_rate *= h / spec.h
    limits = None if stock_limits else spec.joint_limits
    try:
        robot = load_robot(spec.robot, limits) if isinstance(spec.robot, str) else build_robot(spec.robot, limits)
    except ValueError as error:
        if str(spec.path) in str(error):
            raise
        raise ValueError(f"{spec.path}: robot: {error}") from None
    overrides = {key: value for key, value in (("force_bound", force_bound), ("dynamics", dynamics), ("integration", integration),
                                               ("take_off", take_off)) if value is not None}
    try:
        return build_problem(
            robot,
            representation,
            phases,
            h=h,
            target=spec.target,
            costs=spec.costs,
            formulation=dataclasses.replace(spec.formulation, **overrides),
            name=spec.name,
            force_rate=force_rate,
            hint=spec.hint,
            success=spec.success,
            body_clearance=flip_clearance(robot) if spec.body_clearance is None else spec.body_clearance,
            terrain=spec.terrain,
            upside_down_phase=spec.upside_down_phase,
            flip_tilt=spec.flip_tilt,
            total_duration=spec.total_duration,
            limit_share=spec.limit_share,
        )
    except ValueError as error:
        if "representation" in str(error):
            raise
        raise ValueError(f"{spec.path}: {error}") from None
