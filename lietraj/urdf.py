"""Pinocchio models from URDF files, and contact points as frames on them (no :class:`~lietraj.robots.Robot` yet).

Finding example-robot-data's URDFs, the free-flyer root, locking joints, adding a contact point as an
operational frame, and placing points and stances on the ground: what :mod:`lietraj.robots` builds its
robots from.
"""

from __future__ import annotations

import importlib.metadata
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class ContactPoint:
    """A point rigidly attached to a body: ``name`` is the frame added to the model."""

    name: str
    parent_frame: str
    offset: tuple[float, float, float]


def robots_directory() -> Path:
    """example-robot-data's ``robots/`` folder, found from the installed distribution."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as error:
        raise RuntimeError("example-robot-data is not installed: pip install example-robot-data") from error
    for file in dist.files or ():
        parts = Path(str(file)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            return Path(dist.locate_file(Path(*parts[: i + 1])))
    raise RuntimeError("example-robot-data is installed but ships no robots/ folder")


#: How a file names a file of the installed example-robot-data, wherever it is installed (a task file's
#: ``[robot]`` table, a result file): ``package://example-robot-data/robots/...``; and ``package://`` alone
#: names the folder that holds it (where its meshes' ``package://`` URIs resolve).
PACKAGE = "package://example-robot-data/"
PACKAGES_FOLDER = "package://"


def portable_path(path: str | Path, folder: str | Path) -> str:
    """``path`` as a file in ``folder`` names it: within the installed example-robot-data by ``package://``
    (:data:`PACKAGE`, :data:`PACKAGES_FOLDER`), else relative to ``folder``; never this install's prefix."""
    path, share = Path(path).resolve(), robots_directory().parent.resolve()
    if path == share.parent:
        return PACKAGES_FOLDER
    if path.is_relative_to(share):
        return PACKAGE + path.relative_to(share).as_posix()
    return Path(os.path.relpath(path, Path(folder).resolve())).as_posix()


def installed_path(text: str, folder: str | Path) -> Path:
    """The path that ``text`` (:func:`portable_path`'s, or absolute, as older files hold) names in a file in
    ``folder``, on this install."""
    if text == PACKAGES_FOLDER:
        return robots_directory().parent.parent
    if text.startswith(PACKAGE):
        return robots_directory().parent / text[len(PACKAGE):]
    return Path(folder) / text


#: The frame types a name is looked up in, in order: a point's parent frame (a link, else a frame on one,
#: else a joint), and a point itself (lietraj's operational frames, else a frame of the URDF).
PARENT_TYPES = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT, pin.FrameType.SENSOR)
POINT_TYPES = (pin.FrameType.OP_FRAME, pin.FrameType.BODY, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT, pin.FrameType.SENSOR)


def find_frame(model: pin.Model, name: str, types: tuple[pin.FrameType, ...]) -> int | None:
    """The id of the frame named ``name`` of the first of ``types`` that has one, else None. A URDF may
    name a link and a joint alike (ANYmal C's ``LF_KFE``): Pinocchio's look-up without a type then raises
    "Several frames match the filter"."""
    for frame_type in types:
        if model.existFrame(name, frame_type):
            return model.getFrameId(name, frame_type)
    return None


def parent_frame_id(model: pin.Model, point: ContactPoint) -> int:
    """The id of a contact point's parent frame (:data:`PARENT_TYPES`); ValueError if the model has none."""
    parent_id = find_frame(model, point.parent_frame, PARENT_TYPES)
    if parent_id is None:
        raise ValueError(f"contact point {point.name!r}: the model has no frame {point.parent_frame!r}")
    return parent_id


def add_contact_points(model: pin.Model, points: list[ContactPoint]) -> None:
    """Add each point as an OP_FRAME on its parent frame's joint, offset in the parent frame."""
    for point in points:
        parent_id = parent_frame_id(model, point)
        parent = model.frames[parent_id]
        placement = parent.placement * pin.SE3(np.eye(3), np.asarray(point.offset, dtype=float))
        model.addFrame(pin.Frame(point.name, parent.parentJoint, parent_id, placement, pin.FrameType.OP_FRAME))


def _point_height(model: pin.Model, data: pin.Data, point: ContactPoint) -> tuple[float, pin.SE3]:
    """The point's height and its parent frame's placement (``data`` after frame kinematics)."""
    parent = data.oMf[parent_frame_id(model, point)]
    return float((parent * pin.SE3(np.eye(3), np.asarray(point.offset, dtype=float))).translation[2]), parent


def snap_to_ground(model: pin.Model, stance_q: np.ndarray, point: ContactPoint) -> ContactPoint:
    """The point moved along the world vertical so that it lies on z = 0 at ``stance_q``."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, stance_q)
    height, parent = _point_height(model, data, point)
    if abs(height) > 1e-3:
        raise ValueError(f"contact point {point.name!r} is {height:.4f} m off the ground at the stance pose")
    offset = np.asarray(point.offset) - parent.rotation.T @ np.array([0.0, 0.0, height])
    return ContactPoint(point.name, point.parent_frame, tuple(float(c) for c in offset))


def lower_to_ground(model: pin.Model, stance_q: np.ndarray, points: list[ContactPoint]) -> np.ndarray:
    """``stance_q`` with the base moved vertically so that the highest and the lowest of ``points`` are
    as far above as below z = 0 (for one point, or level points: on it)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, stance_q)
    heights = [_point_height(model, data, point)[0] for point in points]
    q = np.array(stance_q, dtype=float)
    q[2] -= 0.5 * (max(heights) + min(heights))
    return q


def urdf_root_joint(urdf_path: str | Path) -> pin.JointModel | None:
    """The root joint to add to the URDF's model: a free-flyer, or None if the URDF declares its own
    floating joint (its first joint, a ``floating`` joint from the root link)."""
    model = pin.buildModelFromUrdf(str(urdf_path))
    if model.njoints > 1 and model.parents[1] == 0 and model.joints[1].shortname() == "JointModelFreeFlyer":
        return None
    return pin.JointModelFreeFlyer()


def urdf_model(urdf_path: str | Path) -> pin.Model:
    """The URDF's model with a free-flyer root (its own floating joint, if it declares one)."""
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise FileNotFoundError(f"no URDF at {urdf_path}")
    root = urdf_root_joint(urdf_path)
    model = pin.buildModelFromUrdf(str(urdf_path)) if root is None else pin.buildModelFromUrdf(str(urdf_path), root)
    others = [model.names[j] for j in range(2, model.njoints) if model.parents[j] == 0]
    if others:
        raise ValueError(f"{urdf_path}: joints {others} hang from the world beside the floating base")
    return model


def reduced_model(model: pin.Model, locked_joints: tuple[str, ...], name: str = "") -> pin.Model:
    """``model`` with ``locked_joints`` locked at their neutral position."""
    if not locked_joints:
        return model
    unknown = [j for j in locked_joints if not model.existJointName(j)]
    if unknown:
        raise ValueError(f"robot {name!r}: no joints named {unknown}")
    return pin.buildReducedModel(model, [model.getJointId(j) for j in locked_joints], pin.neutral(model))
