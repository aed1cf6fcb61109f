"""Task files: declarative TOML (``problems/*.toml``) -> :class:`~lietraj.problem.Problem`.

A task file holds ``robot`` (a robot's name, or a ``[robot]`` table for a robot
of your own: :mod:`lietraj.robot_spec`), ``h`` (s), an optional ``target_displacement`` (m,
world x y z), at most one of ``target_yaw`` (rad, about the world z),
``target_rpy`` ([roll, pitch, yaw] rad, R = Rz Ry Rx) and ``target_quaternion``
([x, y, z, w]) turning the start's base orientation (world frame) into the
target's, ``w_q``, ``w_a``, optional ``force_rate`` (N per node), optional ``torque_rate`` (1/s: each joint's effort
limits per second), ``description``,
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
:class:`~lietraj.formulation.Formulation`, :class:`~lietraj.problem.HintSpec` or :class:`~lietraj.problem.ProblemSpec`.

One reader for one file format, so that every key is validated in one place and every error names
the file and the key the same way (the ``[terrain]`` table: :mod:`lietraj.task_terrain`).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import pinocchio as pin

from .flip import FAR_STEP, Flip, flip_keys, lead_phases, read_flip_table, split_phases
from .phases import Phase, phase_nodes, scale_steps
from .formulation import Costs, Formulation, Target
from .problem import Problem, problem_of
from .problem_spec import HintSpec, ProblemSpec, SuccessSpec
from .representations import takes_representation
from .robot_spec import RobotSpec, build_robot, read_robot_table
from .robots import JointLimits, Robot, load_robot, with_joint_limits
from .task_file import TaskFile
from .task_terrain import read_terrain_table

STUDY_TASKS = ("walk", "hopscotch", "big-jump", "handstand", "backflip", "sideflip")

_TOP_KEYS = {"description", "robot", "h", "target_displacement", "w_q", "w_a", "force_rate", "torque_rate", "phases", "orientation_hint", "success", "body_clearance", "clearance_margin", "force_bound", "dynamics", "integration", "contact_rows", "warm_start_contacts", "warm_start_flight", "take_off", "touch_down", "friction_cone", "upside_down_phase", "flip_tilt", "joint_limits", "limit_share", "friction_share", "max_iter", "controller", "total_duration",
             "target_yaw", "target_rpy", "target_quaternion", "terrain", "flip"}
_REQUIRED = ("robot", "h", "phases")
_PHASE_KEYS = {"contacts", "duration", "h"}
_HINT_KEYS = {"phase", "axis", "angle", "ramp"}
_SUCCESS_KEYS = {"flip_axis", "inverted_phase"}
_LIMIT_KEYS = {"effort", "velocity", "lower", "upper"}
#: The keys that are fields of an option object (:mod:`lietraj.formulation`); a key left out gets its field's
#: default, there or in :class:`~lietraj.problem.ProblemSpec`.
_FORMULATION_KEYS = tuple(field.name for field in dataclasses.fields(Formulation))
_COST_KEYS = tuple(field.name for field in dataclasses.fields(Costs))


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


@dataclass(frozen=True, kw_only=True)
class TaskSpec(ProblemSpec):
    """A parsed, validated task file: a problem's options (:class:`~lietraj.problem.ProblemSpec`; ``name``
    the file's stem; ``body_clearance`` None: a flip's, chosen by the robot) and the file's own keys: its
    ``path``, ``description``, ``robot`` (a name or a ``[robot]`` table), ``joint_limits`` and ``flip``."""

    path: Path
    robot: str | RobotSpec
    description: str = ""
    joint_limits: dict[str, JointLimits] | None = None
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
    file = TaskFile(path)
    file.check_keys(raw, _TOP_KEYS, _REQUIRED)
    phases = read_phases(file, raw["phases"])
    pieces, flip = [[i] for i in range(len(phases))], None
    robot = read_robot(file, raw["robot"])
    if "flip" in raw:
        built, h = file.made(task_robot, robot), file.number(raw["h"], "h", positive=True)
        flip = read_flip_table(raw["flip"], phases, built, h, file.fail, file.check_keys, file.number)
        raw = flip_keys(flip, raw)
        stepped, leads = flip, [[i] for i in range(len(phases))]
        if flip.lead:
            phases, leads, stepped = lead_phases(phases, flip, built)
        phases, steps = split_phases(phases, stepped, h, file.fail, [i for i, lead in enumerate(leads) for _ in lead])
        pieces = [[k for j in lead for k in steps[j]] for lead in leads]
    options: dict[str, Any] = {}
    if "total_duration" in raw:
        options["total_duration"] = file.pair(raw["total_duration"], "total_duration")
    if "orientation_hint" in raw:
        options["hint"] = read_hint(file, raw["orientation_hint"], pieces)
    options["success"], upside_down_phase = read_success(file, raw, pieces)
    if upside_down_phase is not None:
        options["upside_down_phase"] = upside_down_phase
    if "body_clearance" in raw or flip:
        options["body_clearance"] = read_body_clearance(file, raw.get("body_clearance"))
    if "clearance_margin" in raw:
        options["clearance_margin"] = file.number(raw["clearance_margin"], "clearance_margin")
    if "force_rate" in raw:
        options["force_rate"] = file.number(raw["force_rate"], "force_rate", positive=True)
    if "torque_rate" in raw:
        options["torque_rate"] = file.number(raw["torque_rate"], "torque_rate", positive=True)
    if "flip_tilt" in raw:
        options["flip_tilt"] = file.number(raw["flip_tilt"], "flip_tilt", positive=True)
    for share in ("limit_share", "friction_share"):
        if share in raw:
            options[share] = file.number(raw[share], share, positive=True)
    if "max_iter" in raw:
        options["max_iter"] = raw["max_iter"]
    if "controller" in raw:
        options["controller"] = raw["controller"]
    if "terrain" in raw:
        if not isinstance(raw["terrain"], dict):
            file.fail("terrain must be a table ([terrain])")
        options["terrain"] = read_terrain_table(raw["terrain"], path, file.fail, file.check_keys, file.number)
    return file.made(
        TaskSpec,
        name=path.stem,
        path=path,
        description=str(raw.get("description", "")),
        robot=robot,
        h=file.number(raw["h"], "h", positive=True),
        phases=tuple(phases),
        target=read_target(file, raw),
        costs=file.made(Costs, **{key: file.number(raw[key], key) for key in _COST_KEYS if key in raw}),
        formulation=file.made(Formulation, **{key: raw[key] for key in _FORMULATION_KEYS if key in raw}),
        joint_limits=read_joint_limits(file, raw["joint_limits"]) if "joint_limits" in raw else None,
        flip=flip,
        **options,
    )


def read_phases(file: TaskFile, tables: Any) -> list[Phase]:
    """The ``[[phases]]`` tables: contacts, a duration (s) or a range of it, an optional own step h (s)."""
    if not isinstance(tables, list) or not tables:
        file.fail("phases must be a non-empty list of [[phases]] tables")
    phases = []
    for i, phase in enumerate(tables):
        file.check_keys(phase, _PHASE_KEYS, ("contacts", "duration"), f"phases[{i}]: ")
        if not isinstance(phase["contacts"], list) or not all(isinstance(c, str) for c in phase["contacts"]):
            file.fail(f"phases[{i}].contacts must be a list of contact group (or contact point) names")
        step = file.number(phase["h"], f"phases[{i}].h", positive=True) if "h" in phase else None
        duration = phase["duration"]
        if isinstance(duration, list):
            duration = file.pair(duration, f"phases[{i}].duration", positive=True)
            if not duration[0] < duration[1]:
                file.fail(f"phases[{i}].duration: the range's lower bound must be below its upper, got {list(duration)}")
        else:
            duration = file.number(duration, f"phases[{i}].duration", positive=True)
        phases.append(Phase(tuple(phase["contacts"]), duration, step))
    return phases


def piece(file: TaskFile, pieces: list[list[int]], index: Any, key: str) -> int:
    """The phase the file's phase ``index`` became (one piece: a phase that [flip] splits cannot be named)."""
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(pieces):
        file.fail(f"{key} must be a phase index (0..{len(pieces) - 1}), got {index!r}")
    if len(pieces[index]) != 1:
        file.fail(f"{key} names phase {index}, which [flip] splits where its step changes: give that phase its own h")
    return pieces[index][0]


def read_hint(file: TaskFile, table: Any, pieces: list[list[int]]) -> HintSpec:
    """The ``[orientation_hint]`` table: phase, angle (rad), optional axis and ramp."""
    file.check_keys(table, _HINT_KEYS, ("phase", "angle"), "orientation_hint: ")
    given = {"axis": file.vector(table["axis"], "orientation_hint.axis")} if "axis" in table else {}
    if "ramp" in table:
        given["ramp"] = bool(table["ramp"])
    phase = int(table["phase"])
    if not 0 <= phase < len(pieces):
        file.fail(f"orientation_hint.phase {phase} is not a phase index (0..{len(pieces) - 1})")
    return HintSpec(piece(file, pieces, phase, "orientation_hint.phase"), file.number(table["angle"], "orientation_hint.angle"), **given)


def read_success(file: TaskFile, raw: dict, pieces: list[list[int]]) -> tuple[SuccessSpec, int | None]:
    """The ``[success]`` table (flip_axis, inverted_phase) and ``upside_down_phase``."""
    success = raw.get("success", {})
    file.check_keys(success, _SUCCESS_KEYS, (), "success: ")
    flip_axis = file.vector(success["flip_axis"], "success.flip_axis") if "flip_axis" in success else None
    inverted_phase, upside_down_phase = success.get("inverted_phase"), raw.get("upside_down_phase")
    inverted_phase = None if inverted_phase is None else piece(file, pieces, inverted_phase, "success.inverted_phase")
    upside_down_phase = None if upside_down_phase is None else piece(file, pieces, upside_down_phase, "upside_down_phase")
    return SuccessSpec(flip_axis, inverted_phase), upside_down_phase


def read_body_clearance(file: TaskFile, value: Any) -> bool | tuple[str, ...] | None:
    """true, false or a list of joint-name patterns (None, a [flip]'s without the key: chosen by the robot)."""
    if isinstance(value, list) and value and all(isinstance(p, str) for p in value):
        return tuple(value)
    if value is not None and not isinstance(value, bool):
        file.fail(f"body_clearance must be true, false or a list of joint-name patterns, got {value!r}")
    return value


def read_target(file: TaskFile, raw: dict) -> Target:
    """``target_displacement`` and at most one of ``target_yaw``, ``target_rpy``, ``target_quaternion``."""
    turns = [key for key in ("target_yaw", "target_rpy", "target_quaternion") if key in raw]
    if len(turns) > 1:
        file.fail(f"give at most one of {', '.join(turns)}")
    quaternion = None
    if "target_yaw" in raw:
        quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, file.number(raw["target_yaw"], "target_yaw")))
    elif "target_rpy" in raw:
        quaternion = pin.Quaternion(pin.rpy.rpyToMatrix(np.array(file.vector(raw["target_rpy"], "target_rpy"))))
    elif "target_quaternion" in raw:
        value = raw["target_quaternion"]
        if not isinstance(value, list) or len(value) != 4:
            file.fail(f"target_quaternion must be a list of 4 numbers [x, y, z, w], got {value!r}")
        coeffs = np.array([file.number(v, "target_quaternion") for v in value])
        if not np.linalg.norm(coeffs) > 1e-6:
            file.fail("target_quaternion must not be zero")
        quaternion = pin.Quaternion(coeffs / np.linalg.norm(coeffs))
    displacement = {"displacement": file.vector(raw["target_displacement"], "target_displacement")} if "target_displacement" in raw else {}
    return file.made(Target, **displacement, rotation=None if quaternion is None else quaternion.toRotationMatrix())


def read_robot(file: TaskFile, value: Any) -> str | RobotSpec:
    """A robot's name, or a ``[robot]`` table (:mod:`lietraj.robot_spec`)."""
    if isinstance(value, dict):
        return read_robot_table(value, file.path)
    if not isinstance(value, str):
        file.fail(f"robot must be a robot's name or a [robot] table, got {value!r}")
    return value


def task_robot(robot: str | RobotSpec, limits: dict[str, JointLimits] | None = None) -> Robot:
    """The robot a task file names or describes (a name or a ``[robot]`` table), with ``limits`` over its URDF's; an
    unknown name's error names the key."""
    if isinstance(robot, RobotSpec):
        return build_robot(robot, limits)
    try:
        named = load_robot(robot)
    except ValueError as error:
        raise ValueError(f"robot: {error}") from None
    return with_joint_limits(named, limits) if limits else named


def read_joint_limits(file: TaskFile, table: Any) -> dict[str, JointLimits]:
    """The ``[joint_limits]`` table: joint name (or pattern) = { effort, velocity, lower, upper }."""
    if not isinstance(table, dict):
        file.fail("joint_limits must be a table of joint name (or pattern) = { effort = .., velocity = .., lower = .., upper = .. }")
    parsed = {}
    for joint, limits in table.items():
        if not isinstance(limits, dict):
            file.fail(f"joint_limits.{joint} must be a table of {', '.join(sorted(_LIMIT_KEYS))}")
        file.check_keys(limits, _LIMIT_KEYS, (), f"joint_limits.{joint}: ")
        values = {k: file.number(v, f"joint_limits.{joint}.{k}") for k, v in limits.items()}
        try:
            parsed[joint] = JointLimits(**values)
        except ValueError as error:
            file.fail(f"joint_limits.{joint}: {error}")
    return parsed


@takes_representation
def load_problem(task: str | Path, representation: str = "se3", *, stock_limits: bool = False,
                 force_bound: str | None = None, dynamics: str | None = None, integration: str | None = None,
                 contact_rows: str | None = None, take_off: str | None = None, touch_down: str | None = None,
                 warm_start_flight: str | None = None, warm_start_contacts: str | None = None, h: float | None = None,
                 free_durations: float | None = None) -> Problem:
    """The problem of a study task (by name, e.g. "backflip") or of your own task file, in a representation.

    ``stock_limits`` ignores the file's ``[joint_limits]`` (the URDF's limits as they are);
    ``force_bound`` replaces the file's form of the force bound, ``dynamics`` its form of
    the node dynamics, ``integration`` its scheme between the nodes, ``contact_rows`` its contact rows,
    ``take_off`` and ``touch_down`` its forms of a contact point's take-off and touch-down, ``warm_start_flight`` its
    warm start's flights, ``warm_start_contacts`` its warm start's contact positions and forces (:data:`~lietraj.formulation.FORMS`). ``h`` replaces
    the file's step and scales the phases' own steps alike (the phase durations must be multiples of them); the
    force-rate bound, given per node, is scaled with it, so
    that the bound per second is the file's (the torque-rate bound is per second already). ``free_durations`` (a fraction, 0 < f < 1) makes every
    phase of fixed duration d a decision within d (1 -+ f), at the same node count (the phases with a
    range keep theirs).
    """
    spec = read_task(task)
    changes: dict[str, Any] = {}
    if free_durations is not None:
        if not 0 < free_durations < 1:
            raise ValueError(f"free_durations must be a fraction between 0 and 1, got {free_durations}")
        changes["phases"] = freed(spec.phases, free_durations)
    if h is not None:
        if not h > 0:
            raise ValueError(f"the step h must be > 0, got {h}")
        changes.update(h=h, phases=scale_steps(list(changes.get("phases", spec.phases)), h / spec.h))
        if spec.force_rate is not None:
            changes["force_rate"] = spec.force_rate * h / spec.h
    limits = None if stock_limits else spec.joint_limits
    try:
        robot = task_robot(spec.robot, limits)
    except ValueError as error:
        if str(spec.path) in str(error):
            raise
        raise ValueError(f"{spec.path}: robot: {error}") from None
    forms = {key: value for key, value in (("force_bound", force_bound), ("dynamics", dynamics), ("integration", integration),
                                            ("contact_rows", contact_rows), ("take_off", take_off),
                                            ("touch_down", touch_down), ("warm_start_flight", warm_start_flight),
                                            ("warm_start_contacts", warm_start_contacts))
             if value is not None}
    try:
        return problem_of(robot, representation, dataclasses.replace(
            spec, formulation=dataclasses.replace(spec.formulation, **forms), **changes))
    except ValueError as error:
        if "representation" in str(error):
            raise
        raise ValueError(f"{spec.path}: {error}") from None


def freed(phases: Sequence[Phase], fraction: float) -> list[Phase]:
    """The phases with each fixed duration d made a decision within d (1 -+ ``fraction``) (a range kept as it is)."""
    return [phase if phase.duration_range is not None else
            Phase(phase.contacts, (phase.duration * (1 - fraction), phase.duration * (1 + fraction)), phase.h)
            for phase in phases]
