"""Checks of a problem's boundary configurations: finite, within the joint limits, standing on the terrain."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .robots import Robot
from .terrain import Terrain


#: How far (m) a contact point of the start or target stance may be off the terrain (the verifier's contact height).
STANCE_TOLERANCE = 1e-4


def check_stance(robot: Robot, terrain: Terrain, q: np.ndarray, points: tuple[str, ...], what: str) -> None:
    """Raise ValueError unless the contact points ``points`` lie on the terrain at q (within
    :data:`STANCE_TOLERANCE`, and over a height map's grid). On flat ground the robots' stances are
    snapped onto it already (:func:`lietraj.robots.snap_to_ground`); nothing to check."""
    if terrain.flat or not points:
        return
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    positions = np.array([data.oMf[robot.frame_id(p)].translation for p in points])
    outside = terrain.outside_map(positions[:, :2])
    if outside.any():
        name, (x, y) = points[int(np.argmax(outside))], positions[int(np.argmax(outside)), :2]
        raise ValueError(f"terrain: the {what} stance puts contact point {name} at ({x:.3f}, {y:.3f}), beyond the height map's grid")
    gap = positions[:, 2] - terrain.height(positions[:, :2])[0]
    worst = int(np.argmax(np.abs(gap)))
    if abs(gap[worst]) > STANCE_TOLERANCE:
        x, y = positions[worst, :2]
        side = "above" if gap[worst] > 0 else "below"
        raise ValueError(f"terrain: the {what} stance puts contact point {points[worst]} {abs(gap[worst]):.4f} m {side} "
                         f"the terrain at ({x:.3f}, {y:.3f}); move the blocks or the target_displacement so that it stands on it")


def check_configuration(robot: Robot, q: np.ndarray, what: str) -> None:
    """Raise ValueError if q has the wrong size, is not finite, or leaves the joint limits."""
    model = robot.model
    if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{what} configuration must be {model.nq} finite numbers, got shape {q.shape}")
    joints = q[7:]
    low, high = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    outside = np.flatnonzero((joints < low - 1e-9) | (joints > high + 1e-9))
    if outside.size:
        names = [joint_name_of_q(model, 7 + i) for i in outside]
        raise ValueError(f"{what} configuration leaves the joint limits at {names}")


def joint_name_of_q(model: pin.Model, index_q: int) -> str:
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if joint.idx_q <= index_q < joint.idx_q + joint.nq:
            return model.names[joint_id]
    return f"q[{index_q}]"
