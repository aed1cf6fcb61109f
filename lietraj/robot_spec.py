"""A robot of your own in a task file: the ``[robot]`` table -> :class:`~lietraj.robots.Robot`.

Keys (paths relative to the task file, or ``package://example-robot-data/...`` for a
file of the installed example-robot-data)::

    [robot]
    name = "solo12"                       # optional, default the URDF's file name
    urdf = "robots/solo12.urdf"           # its own floating joint is used if it declares one
    package_dir = "robots"                # optional: where its package:// meshes are (default for a
                                          # package://example-robot-data URDF: that package's folder)
    locked_joints = ["..."]               # optional: joints held at zero
    stance = { srdf = "solo.srdf", state = "standing" }   # or the configuration: a list of nq numbers
    ground_groups = ["FL", "FR"]          # optional, default every group: on the ground at the stance

    [robot.contacts]                      # group = the points it holds, on frames of the URDF
    FL = [{ frame = "FL_contact", parent = "FL_FOOT", offset = [0.0, 0.0, 0.0] }]

An SRDF stance gets its base height found: the base moves vertically until the
ground groups' points are as far above as below z = 0; then, as for a configuration
stance, each of them must be within 1 mm of the ground and is snapped onto it
(:func:`lietraj.robots.custom_robot`). Every error names the task file and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .robots import (ROBOTS, ContactPoint, JointLimits, Robot, custom_robot, lower_to_ground, reduced_model, robots_directory,
                     urdf_model, with_joint_limits)
from .urdf import PACKAGE, PARENT_TYPES, find_frame, installed_path

_KEYS = {"name", "urdf", "package_dir", "locked_joints", "stance", "ground_groups", "contacts"}
_REQUIRED = ("urdf", "stance", "contacts")
_POINT_KEYS = {"frame", "parent", "offset"}
_STANCE_KEYS = {"srdf", "state"}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


@dataclass(frozen=True)
class RobotSpec:
    """A parsed ``[robot]`` table: files resolved, the stance a configuration or an SRDF state."""

    task_path: Path
    name: str
    urdf: Path
    package_dir: Path | None
    contacts: dict[str, tuple[ContactPoint, ...]]
    locked_joints: tuple[str, ...]
    ground_groups: tuple[str, ...]
    stance_q: tuple[float, ...] | None = None
    srdf: Path | None = None
    state: str | None = None


def read_robot_table(table: Mapping, task_path: Path) -> RobotSpec:
    """Parse and check a ``[robot]`` table of the task file at ``task_path`` (its files must exist)."""

    def fail(key: str, message: str):
        raise ValueError(f"{task_path}: robot.{key}: {message}")

    for key in table:
        if key not in _KEYS:
            fail(key, f"unknown key (allowed: {', '.join(sorted(_KEYS))})")
    for key in _REQUIRED:
        if key not in table:
            fail(key, "missing key")

    def file(key: str, value, folder: bool = False) -> Path:
        if not isinstance(value, str) or not value:
            fail(key, f"must be a path, got {value!r}")
        path = installed_path(value, task_path.parent).resolve()
        if not (path.is_dir() if folder else path.is_file()):
            fail(key, f"no {'folder' if folder else 'file'} {path}")
        return path

    def names(key: str) -> tuple[str, ...]:
        value = table.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            fail(key, f"must be a list of names, got {value!r}")
        return tuple(value)

    urdf = file("urdf", table["urdf"])
    if "package_dir" in table:
        package_dir = file("package_dir", table["package_dir"], folder=True)
    else:
        package_dir = robots_directory().parent.parent if table["urdf"].startswith(PACKAGE) else None
    name = table.get("name", urdf.stem)
    if not isinstance(name, str) or not name:
        fail("name", f"must be a name, got {name!r}")
    if name in ROBOTS:
        fail("name", f"{name!r} is a built-in robot's name; choose another")

    contacts = table["contacts"]
    if not isinstance(contacts, dict) or not contacts:
        fail("contacts", "must be a table of group = [{ frame = .., parent = .., offset = [x, y, z] }, ..]")
    groups = {}
    for group, points in contacts.items():
        if not isinstance(points, list) or not points:
            fail(f"contacts.{group}", "must be a non-empty list of { frame = .., parent = .., offset = [x, y, z] }")
        groups[group] = []
        for i, point in enumerate(points):
            key = f"contacts.{group}[{i}]"
            if not isinstance(point, dict):
                fail(key, "must be a table { frame = .., parent = .., offset = [x, y, z] }")
            unknown = [f"unknown key {k!r}" for k in sorted(set(point) - _POINT_KEYS)]
            unknown += [f"missing key {k!r}" for k in ("frame", "parent") if k not in point]
            if unknown:
                fail(key, f"{', '.join(unknown)} (keys: frame, parent, optional offset)")
            offset = point.get("offset", [0.0, 0.0, 0.0])
            if not isinstance(offset, list) or len(offset) != 3 or not all(map(_is_number, offset)):
                fail(f"{key}.offset", f"must be a list of 3 numbers (m, in the parent frame), got {offset!r}")
            groups[group].append(ContactPoint(str(point["frame"]), str(point["parent"]), tuple(float(c) for c in offset)))
    ground = names("ground_groups") if "ground_groups" in table else tuple(groups)
    unknown = [g for g in ground if g not in groups]
    if unknown:
        fail("ground_groups", f"{unknown} are not contact groups ({', '.join(groups)})")

    stance = table["stance"]
    fields = {}
    if isinstance(stance, list):
        if not all(map(_is_number, stance)):
            fail("stance", "must be a list of numbers (a configuration in Pinocchio format)")
        fields["stance_q"] = tuple(float(c) for c in stance)
    elif isinstance(stance, dict):
        if set(stance) != _STANCE_KEYS or not isinstance(stance["state"], str):
            fail("stance", "must be { srdf = FILE, state = NAME } or a list of numbers")
        fields["srdf"], fields["state"] = file("stance.srdf", stance["srdf"]), stance["state"]
    else:
        fail("stance", f"must be {{ srdf = FILE, state = NAME }} or a list of numbers, got {stance!r}")
    return RobotSpec(task_path, name, urdf, package_dir, {g: tuple(p) for g, p in groups.items()},
                     names("locked_joints"), ground, **fields)


def build_robot(spec: RobotSpec, joint_limits: Mapping[str, JointLimits] | None = None) -> Robot:
    """The robot of a ``[robot]`` table, with optional joint-limit overrides; errors name the file and key."""

    def fail(key: str, message: str):
        raise ValueError(f"{spec.task_path}: robot.{key}: {message}")

    try:
        full = urdf_model(spec.urdf)
    except ValueError as error:  # also Pinocchio's, on a file that is not a URDF
        fail("urdf", str(error))
    unknown = [j for j in spec.locked_joints if not full.existJointName(j)]
    if unknown:
        fail("locked_joints", f"{spec.urdf.name} has no joints {unknown}")
    model = reduced_model(full, spec.locked_joints)
    for group, points in spec.contacts.items():
        for i, point in enumerate(points):
            if find_frame(model, point.parent_frame, PARENT_TYPES) is None:
                fail(f"contacts.{group}[{i}].parent", f"{spec.urdf.name} has no frame {point.parent_frame!r}")
            if model.existFrame(point.name):
                fail(f"contacts.{group}[{i}].frame", f"{spec.urdf.name} has a frame {point.name!r} already; name the point otherwise")
    if spec.stance_q is not None:
        stance = np.array(spec.stance_q)
        if stance.shape != (model.nq,):
            fail("stance", f"has {stance.size} numbers, the model needs {model.nq} (Pinocchio format, base x y z qx qy qz qw first)")
    else:
        try:
            pin.loadReferenceConfigurations(model, str(spec.srdf), False)
        except (RuntimeError, ValueError) as error:  # Pinocchio's, on a file that is not an SRDF
            fail("stance.srdf", f"{spec.srdf} is not a readable SRDF: {error}")
        states = [entry.key() for entry in model.referenceConfigurations]
        if spec.state not in states:
            fail("stance.state", f"{spec.srdf.name} has no state {spec.state!r} (states: {', '.join(states) or 'none'})")
        ground = [p for g in spec.ground_groups for p in spec.contacts[g]]
        stance = lower_to_ground(model, np.array(model.referenceConfigurations[spec.state]), ground)
    try:
        robot = custom_robot(spec.name, spec.urdf, stance, {g: list(p) for g, p in spec.contacts.items()},
                             spec.package_dir, spec.locked_joints, spec.ground_groups)
    except ValueError as error:
        fail("stance", str(error))
    return with_joint_limits(robot, joint_limits) if joint_limits else robot
