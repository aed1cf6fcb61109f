"""Robot models from example-robot-data, with contact points and stance poses.

A :class:`Robot` bundles a Pinocchio model (free-flyer root), its stance
configuration (Pinocchio format, quaternion x, y, z, w) and named contact
groups. Each contact point is an extra operational frame added at load time,
so its world position is ``data.oMf[frame_id].translation``.

Over 300 lines: the study's robots, the built-in tiny one, robots of your own and the limit
overrides all end in the same :class:`Robot`. The models and contact frames they are built from
are :mod:`lietraj.urdf`'s (its names are importable from here too); the task-file side of your own
robot is :mod:`lietraj.robot_spec`'s.
"""

from __future__ import annotations

import dataclasses
import fnmatch
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .urdf import (POINT_TYPES, ContactPoint, add_contact_points, find_frame, lower_to_ground, reduced_model, robots_directory,
                   snap_to_ground, urdf_model, urdf_root_joint)

__all__ = ["GRAVITY", "ROBOTS", "ContactPoint", "JointLimits", "Robot", "add_contact_points", "custom_robot", "g1", "go2",
           "load_robot", "lower_to_ground", "reduced_model", "robot_from_spec", "robot_from_urdf", "robot_of",
           "robots_directory", "snap_to_ground", "talos", "tiny", "urdf_model", "urdf_root_joint", "with_joint_limits"]

#: m/s^2, the one gravity: every robot's model gets (0, 0, -GRAVITY) (Pinocchio's default value), and
#: weights come from the model (:attr:`Robot.weight`).
GRAVITY = 9.81


@dataclass(frozen=True)
class JointLimits:
    """Overrides of a joint's URDF limits (None: keep the URDF's): effort (N m or N), velocity
    (rad/s or m/s), lower and upper position (rad or m)."""

    effort: float | None = None
    velocity: float | None = None
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        for name in ("effort", "velocity"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"joint limit {name} must be a positive number, got {value}")
        if self.lower is not None and self.upper is not None and not self.lower <= self.upper:
            raise ValueError(f"joint limit lower {self.lower} is above upper {self.upper}")

    def as_dict(self) -> dict[str, float]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass
class Robot:
    """A floating-base robot ready for transcription.

    ``model`` has a free-flyer root (nq = 7 + nj, nv = 6 + nj);
    ``stance_q`` is (nq,) in Pinocchio format; ``contact_groups`` maps a group
    name ("left_foot", ...) to the names of its contact-point frames.
    ``spec`` holds :func:`custom_robot`'s arguments, JSON-ready (absolute paths), which rebuild the
    robot (:func:`robot_from_spec`); None for robots built otherwise.
    """

    name: str
    model: pin.Model
    stance_q: np.ndarray
    contact_groups: dict[str, tuple[str, ...]]
    urdf_path: Path | None = None
    package_dir: Path | None = None
    locked_joints: tuple[str, ...] = field(default_factory=tuple)
    joint_limits: dict[str, dict[str, float]] = field(default_factory=dict)
    spec: dict | None = None

    def __post_init__(self) -> None:
        self.model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY]), np.zeros(3))

    @property
    def mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def weight(self) -> float:
        """m g in newtons, with the model's gravity."""
        return self.mass * float(np.linalg.norm(self.model.gravity.linear))

    @property
    def contact_points(self) -> tuple[str, ...]:
        """All contact-point frame names, in group order, each once."""
        seen: dict[str, None] = {}
        for names in self.contact_groups.values():
            seen.update(dict.fromkeys(names))
        return tuple(seen)

    def points_of(self, name: str) -> tuple[str, ...]:
        """The contact points a phase's contact name holds: a group's points, or one contact point named by its
        frame (a flip's ``lead`` keeps part of a flat foot down: :func:`~lietraj.flip.lead_phases`)."""
        if name in self.contact_groups:
            return tuple(self.contact_groups[name])
        if name in self.contact_points:
            return (name,)
        raise ValueError(f"robot {self.name!r} has no contact group or point {name!r}; groups: {', '.join(self.contact_groups)}")

    def joint_origin_points(self, patterns: Sequence[str] | None = None) -> tuple[str, ...]:
        """Frames at the origin of every joint (base included), or of the joints whose names match one of
        ``patterns`` (fnmatch, e.g. ``"*_wrist_*"``), named ``<joint>_origin``; added once.

        These are the points a ground clearance keeps above the ground. A pattern that matches no joint
        raises ValueError naming the robot's joints.
        """
        joints = list(self.model.names)[1:]
        if patterns is not None:
            for pattern in patterns:
                if not fnmatch.filter(joints, pattern):
                    raise ValueError(f"body_clearance: no joint of robot {self.name!r} matches {pattern!r}; joints: {', '.join(joints)}")
        names = []
        for joint_id in range(1, self.model.njoints):
            joint = self.model.names[joint_id]
            if patterns is not None and not any(fnmatch.fnmatch(joint, pattern) for pattern in patterns):
                continue
            name = f"{joint}_origin"
            if not self.model.existFrame(name, pin.FrameType.OP_FRAME):
                parent = find_frame(self.model, joint, (pin.FrameType.JOINT,)) or 0
                self.model.addFrame(pin.Frame(name, joint_id, parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
            names.append(name)
        return tuple(names)

    def contact_frames(self) -> dict[str, list]:
        """Each contact point as [parent frame name, [x, y, z] offset in that frame]: what rebuilds it on the URDF."""
        out = {}
        for name in self.contact_points:
            frame = self.model.frames[self.frame_id(name)]
            parent = self.model.frames[frame.parentFrame]
            out[name] = [parent.name, [float(c) for c in parent.placement.actInv(frame.placement).translation]]
        return out

    def frame_id(self, name: str) -> int:
        """The id of a point's frame (:data:`~lietraj.urdf.POINT_TYPES`: lietraj's operational frame first)."""
        frame_id = find_frame(self.model, name, POINT_TYPES)
        if frame_id is None:
            raise ValueError(f"robot {self.name!r} has no frame {name!r}")
        return frame_id


def custom_robot(
    name: str,
    urdf_path: str | Path,
    stance_q: np.ndarray,
    contact_groups: dict[str, list[ContactPoint]],
    package_dir: str | Path | None = None,
    locked_joints: tuple[str, ...] = (),
    ground_groups: tuple[str, ...] | None = None,
) -> Robot:
    """Bring your own robot: a URDF, a stance pose and contact points.

    The model's root is a free-flyer, added unless the URDF declares its own
    floating joint. ``stance_q`` is in Pinocchio format for the reduced model
    (after locking ``locked_joints`` at neutral). ``contact_groups`` maps a group
    name to the points it holds. The points of ``ground_groups`` (default every group,
    as a task file's ``[robot]`` table; ``()`` for none) touch the ground at the
    stance pose: each is moved along the world vertical onto z = 0 (at most 1 mm,
    else ValueError), so that a motion can start and end exactly at the stance
    pose with its feet on the ground.
    """
    ground_groups = tuple(contact_groups) if ground_groups is None else tuple(ground_groups)
    model = reduced_model(urdf_model(urdf_path), tuple(locked_joints), name)
    all_points = [p for points in contact_groups.values() for p in points]
    unique = {p.name: p for p in all_points}
    stance_q = np.asarray(stance_q, dtype=float)
    if stance_q.shape != (model.nq,):
        raise ValueError(f"robot {name!r}: stance_q has shape {stance_q.shape}, the model needs ({model.nq},)")
    unknown = [g for g in ground_groups if g not in contact_groups]
    if unknown:
        raise ValueError(f"robot {name!r}: ground_groups {unknown} are not contact groups")
    on_ground = {p.name for g in ground_groups for p in contact_groups[g]}
    add_contact_points(model, [snap_to_ground(model, stance_q, p) if p.name in on_ground else p for p in unique.values()])
    groups = {group: tuple(p.name for p in points) for group, points in contact_groups.items()}
    spec = {"name": name, "urdf_path": str(Path(urdf_path).resolve()), "stance_q": stance_q.tolist(),
            "contact_groups": {g: [[p.name, p.parent_frame, list(p.offset)] for p in points] for g, points in contact_groups.items()},
            "package_dir": None if package_dir is None else str(Path(package_dir).resolve()),
            "locked_joints": list(locked_joints), "ground_groups": list(ground_groups)}
    return Robot(name, model, stance_q, groups, Path(urdf_path), Path(package_dir) if package_dir else None,
                 tuple(locked_joints), spec=spec)


def robot_from_spec(spec: Mapping) -> Robot:
    """The robot :func:`custom_robot` built with the arguments ``spec`` holds (:attr:`Robot.spec`)."""
    groups = {g: [ContactPoint(name, parent, tuple(offset)) for name, parent, offset in points]
              for g, points in spec["contact_groups"].items()}
    return custom_robot(spec["name"], spec["urdf_path"], np.asarray(spec["stance_q"]), groups, spec["package_dir"],
                        tuple(spec["locked_joints"]), tuple(spec["ground_groups"]))


def robot_from_urdf(urdf_path: str | Path, contact_frames: dict[str, list] | list[str], name: str | None = None) -> Robot:
    """A robot to verify a trajectory with: a URDF (free-flyer root added unless it has its own) and its contact points.

    ``contact_frames`` maps a contact point's name to [parent frame, [x, y, z] offset]
    (as :meth:`Robot.contact_frames` gives), or lists frames of the URDF that are
    the contact points themselves (offset zero). The points are taken as given (no snapping).
    """
    urdf_path = Path(urdf_path)
    model = urdf_model(urdf_path)
    if not isinstance(contact_frames, dict):
        contact_frames = {frame: [frame, [0.0, 0.0, 0.0]] for frame in contact_frames}
    points = [ContactPoint(point, parent, tuple(offset)) for point, (parent, offset) in contact_frames.items()]
    add_contact_points(model, [p for p in points if p.name != p.parent_frame or any(p.offset)])
    robot = Robot(name or urdf_path.stem, model, pin.neutral(model), {p.name: (p.name,) for p in points}, urdf_path)
    for point in robot.contact_points:
        robot.frame_id(point)  # each named point exists
    return robot


def _foot(prefix: str, link: str, offsets: list[tuple[float, float, float]]) -> list[ContactPoint]:
    return [ContactPoint(f"{prefix}_contact_{i}", link, offset) for i, offset in enumerate(offsets)]


def _stance(model: pin.Model, base_z: float, joints: dict[str, float]) -> np.ndarray:
    q = pin.neutral(model)
    q[2] = base_z
    for joint, value in joints.items():
        q[model.joints[model.getJointId(joint)].idx_q] = value
    return q


def talos() -> Robot:
    """Talos full v2, gripper finger joints locked (nq 39, nv 38), stance = SRDF half_sitting."""
    robots = robots_directory()
    urdf = robots / "talos_data/robots/talos_full_v2.urdf"
    full = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    keep = {"universe", "root_joint", "gripper_left_joint", "gripper_right_joint"}
    locked = tuple(n for n in full.names if "gripper" in n and n not in keep)
    x, y, z = 0.1105, 0.067, -0.107
    corners = [(x, y, z), (x, -y, z), (-x, y, z), (-x, -y, z)]
    groups = {
        "left_foot": _foot("left_foot", "leg_left_6_link", corners),
        "right_foot": _foot("right_foot", "leg_right_6_link", corners),
        "left_hand": [ContactPoint("left_hand_contact", "gripper_left_inner_single_link", (0.0, 0.0, 0.0))],
        "right_hand": [ContactPoint("right_hand_contact", "gripper_right_inner_single_link", (0.0, 0.0, 0.0))],
    }
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], pin.neutral(full))
    pin.loadReferenceConfigurations(model, str(robots / "talos_data/srdf/talos.srdf"), False)
    stance = np.array(model.referenceConfigurations["half_sitting"])
    return custom_robot("talos", urdf, stance, groups, robots.parent.parent, locked, ("left_foot", "right_foot"))


def g1() -> Robot:
    """Unitree G1 29-dof rev 1.0 (nq 36, nv 35), knees bent as in the study (docs/study-settings.md)."""
    robots = robots_directory()
    urdf = robots / "g1_description/urdf/g1_29dof_rev_1_0.urdf"
    groups = {
        f"{side}_foot": _foot(
            f"{side}_foot",
            f"{side}_ankle_roll_link",
            [(0.12, 0.03, -0.03), (0.12, -0.03, -0.03), (-0.05, 0.025, -0.03), (-0.05, -0.025, -0.03)],
        )
        for side in ("left", "right")
    } | {
        f"{side}_hand": [ContactPoint(f"{side}_hand_contact", f"{side}_rubber_hand", (0.05, 0.0, 0.0))]
        for side in ("left", "right")
    }
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    bent = {
        f"{side}_{joint}_joint": value
        for side in ("left", "right")
        for joint, value in (("hip_pitch", -0.6), ("knee", 1.2), ("ankle_pitch", -0.6))
    }
    return custom_robot("g1", urdf, _stance(model, 0.6756, bent), groups, robots.parent.parent, ground_groups=("left_foot", "right_foot"))


def go2() -> Robot:
    """Unitree Go2 (nq 19, nv 18); contacts are the existing foot frames."""
    robots = robots_directory()
    urdf = robots / "go2_description/urdf/go2.urdf"
    feet = ("FL", "FR", "RL", "RR")
    groups = {f"{leg}_foot": [ContactPoint(f"{leg}_contact", f"{leg}_foot", (0.0, 0.0, 0.0))] for leg in feet}
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    legs = {f"{leg}_{part}_joint": value for leg in feet for part, value in (("thigh", 0.7), ("calf", -1.5))}
    return custom_robot("go2", urdf, _stance(model, 0.31131, legs), groups, robots.parent.parent, ground_groups=tuple(groups))


def tiny() -> Robot:
    """A small built-in biped for fast tests, from Pinocchio's model-building API (no data files).

    A box base (10 kg) with two legs (hip and knee about y, 0.3 m links) and one arm (shoulder
    about x, 0.2 m): nq 12, nv 11. Contact groups: each foot (a toe and a heel on the shank, so
    that two points share a joint) on the ground at the stance pose, and the hand.
    """
    model = pin.Model()
    eye = np.eye(3)
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
    model.appendBodyToJoint(root, pin.Inertia.FromBox(10.0, 0.3, 0.25, 0.1), pin.SE3.Identity())
    link = pin.Inertia.FromCylinder(1.0, 0.03, 0.3)
    groups = {}
    for side, y in (("left", 0.1), ("right", -0.1)):
        hip = model.addJoint(root, pin.JointModelRY(), pin.SE3(eye, np.array([0.0, y, -0.05])), f"{side}_hip")
        model.appendBodyToJoint(hip, link, pin.SE3(eye, np.array([0.0, 0.0, -0.15])))
        knee = model.addJoint(hip, pin.JointModelRY(), pin.SE3(eye, np.array([0.0, 0.0, -0.3])), f"{side}_knee")
        model.appendBodyToJoint(knee, link, pin.SE3(eye, np.array([0.0, 0.0, -0.15])))
        model.addFrame(pin.Frame(f"{side}_shank", knee, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        groups[f"{side}_foot"] = [ContactPoint(f"{side}_{end}", f"{side}_shank", (x, 0.0, -0.3)) for end, x in (("toe", 0.06), ("heel", -0.04))]
    shoulder = model.addJoint(root, pin.JointModelRX(), pin.SE3(eye, np.array([0.15, 0.0, 0.0])), "shoulder")
    model.appendBodyToJoint(shoulder, pin.Inertia.FromCylinder(0.5, 0.02, 0.2), pin.SE3(eye, np.array([0.0, 0.0, -0.1])))
    model.addFrame(pin.Frame("arm", shoulder, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    groups["hand"] = [ContactPoint("hand_contact", "arm", (0.0, 0.0, -0.2))]
    model.lowerPositionLimit = np.concatenate([-np.ones(7), np.full(5, -2.0)])
    model.upperPositionLimit = np.concatenate([np.ones(7), np.full(5, 2.0)])
    model.velocityLimit = np.full(model.nv, 20.0)
    model.effortLimit = np.full(model.nv, 200.0)
    stance = pin.neutral(model)
    for side in ("left", "right"):
        stance[model.joints[model.getJointId(f"{side}_hip")].idx_q] = 0.3
        stance[model.joints[model.getJointId(f"{side}_knee")].idx_q] = -0.3
    data = model.createData()
    pin.forwardKinematics(model, data, stance)
    stance[2] = 0.3 - data.oMi[model.getJointId("left_knee")].translation[2]  # the soles on z = 0
    add_contact_points(model, [p for points in groups.values() for p in points])
    return Robot("tiny", model, stance, {group: tuple(p.name for p in points) for group, points in groups.items()})


def with_joint_limits(robot: Robot, overrides: Mapping[str, JointLimits | Mapping[str, float]]) -> Robot:
    """A copy of ``robot`` whose joints matching each key (a joint name or an fnmatch pattern such as
    ``"*_ankle_*"``) take that key's limits; later keys win. The root joint (the floating base) has no
    limits and is never matched (``"*"``: every joint after it). A key that matches no joint, or only
    the root, raises ValueError naming the robot's joints. The overrides are kept in ``Robot.joint_limits``."""
    model = pin.Model(robot.model)
    names = list(model.names[2:])  # the joints after the free-flyer
    kept = dict(robot.joint_limits)
    for pattern, limits in overrides.items():
        limits = limits if isinstance(limits, JointLimits) else JointLimits(**limits)
        matched = fnmatch.filter(names, pattern)
        if not matched and fnmatch.fnmatch(model.names[1], pattern):
            raise ValueError(f"joint_limits: {pattern!r} matches only the floating base {model.names[1]!r} of robot {robot.name!r}, "
                             f"which has no limits to override; joints: {', '.join(names)}")
        if not matched:
            raise ValueError(f"joint_limits: no joint of robot {robot.name!r} matches {pattern!r}; joints: {', '.join(names)}")
        for joint_name in matched:
            joint = model.joints[model.getJointId(joint_name)]
            dofs, coords = slice(joint.idx_v, joint.idx_v + joint.nv), slice(joint.idx_q, joint.idx_q + joint.nq)
            for array, index, value in ((model.effortLimit, dofs, limits.effort), (model.velocityLimit, dofs, limits.velocity),
                                        (model.lowerPositionLimit, coords, limits.lower), (model.upperPositionLimit, coords, limits.upper)):
                if value is not None:
                    array[index] = value
        kept[pattern] = limits.as_dict()
    low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    if np.any(low > high):
        bad = [names[i] for i in np.flatnonzero(low > high)]
        raise ValueError(f"joint_limits: lower above upper for {bad} of robot {robot.name!r}")
    return dataclasses.replace(robot, model=model, joint_limits=kept)


ROBOTS = {"talos": talos, "g1": g1, "go2": go2, "tiny": tiny}


def robot_of(result) -> Robot:
    """The robot of a result or trajectory: the study robot it names, else rebuilt from the robot spec it
    keeps (:attr:`Robot.spec`: a robot of your own), else from its URDF and contact frames; with the
    joint-limit overrides it was planned with; ValueError if none."""
    limits = getattr(result, "joint_limits", None)
    if result.robot in ROBOTS:
        return load_robot(result.robot, limits)
    if getattr(result, "robot_spec", None):
        robot = robot_from_spec(result.robot_spec)
    elif getattr(result, "robot_urdf", None) and getattr(result, "contact_frames", None):
        robot = robot_from_urdf(result.robot_urdf, result.contact_frames, result.robot)
    else:
        raise ValueError(f"robot {result.robot!r} is not a study robot ({', '.join(ROBOTS)}) and the file keeps no URDF; give --robot or --urdf")
    return with_joint_limits(robot, limits) if limits else robot


def load_robot(name: str, joint_limits: Mapping[str, JointLimits | Mapping[str, float]] | None = None) -> Robot:
    """A robot by name: one of the study's, "talos", "g1" or "go2", or the small built-in "tiny"; with
    optional limit overrides (:func:`with_joint_limits`)."""
    try:
        robot = ROBOTS[name]()
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; known: {', '.join(ROBOTS)}; "
                         "for a robot of your own, a [robot] table in the task file (README)") from None
    return with_joint_limits(robot, joint_limits) if joint_limits else robot
