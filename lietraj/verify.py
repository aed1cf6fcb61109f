"""Independent checks of a solution from its Pinocchio-format trajectory alone.

:func:`verify` recomputes the physics with Pinocchio, without the NLP's
residuals: unactuated base dynamics, torque limits, friction and force
bounds, contact slip and ground penetration, and semi-implicit Euler
consistency of q, v, a. It also checks what the transcription does not
constrain (the study's formulation keeps only the contact points above the
ground): that no joint origin of the robot goes below the ground. :func:`task_outcome` decides whether the motion did
the task (target reached; for flips a full turn; for the handstand the base upside down).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .problem import FORCE_LIMIT_IN_WEIGHTS, FRICTION_COEFFICIENT, Problem
from .result import Result
from .robots import Robot, load_robot

#: What each verifier maximum is held to (units: N or N m for forces and torques, m, rad, m/s).
TOLERANCES = {
    "base_wrench": 1e-2,
    "torque_excess": 1e-2,
    "friction_excess": 1e-2,
    "force_bound_excess": 1e-2,
    "slip": 1e-4,
    "contact_height": 1e-4,
    "penetration": 1e-4,
    "body_below_ground": 1e-4,
    "velocity_integration": 1e-4,
    "configuration_integration": 1e-4,
}

#: Target reached when the final base pose is within these of the target (m, rad).
TARGET_TOLERANCE = {"position_m": 1e-2, "rotation_rad": 5e-2}


def verify(result: Result, robot: Robot | None = None) -> dict[str, float | bool]:
    """Maxima of the physical violations of ``result`` and ``passed`` (all within :data:`TOLERANCES`)."""
    robot = robot or load_robot(result.robot, result.joint_limits)
    model = robot.model
    data = model.createData()
    h = float(result.times[1] - result.times[0]) if len(result.times) > 1 else 0.0
    frame_ids = [robot.frame_id(name) for name in result.contact_names]
    weight = robot.mass * float(np.linalg.norm(model.gravity.linear))
    effort = model.effortLimit[6:]
    report = dict.fromkeys(TOLERANCES, 0.0)
    heights = np.zeros((len(result.times), len(frame_ids)))
    for k in range(len(result.times)):
        q, v, a = result.q[k], result.v[k], result.a[k]
        pin.framesForwardKinematics(model, data, q)
        generalized = pin.rnea(model, data, q, v, a)
        pin.computeJointJacobians(model, data, q)
        for j, frame in enumerate(frame_ids):
            heights[k, j] = data.oMf[frame].translation[2]
            force = result.forces[k, j]
            if not result.in_contact[k, j]:
                continue
            jacobian = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            generalized = generalized - jacobian.T @ force
            fx, fy, fz = force
            cone = max(abs(fx) - FRICTION_COEFFICIENT * fz, abs(fy) - FRICTION_COEFFICIENT * fz, -fz)
            report["friction_excess"] = max(report["friction_excess"], cone)
            report["force_bound_excess"] = max(report["force_bound_excess"], np.linalg.norm(force) - FORCE_LIMIT_IN_WEIGHTS * weight)
            report["contact_height"] = max(report["contact_height"], abs(heights[k, j]))
        lowest_joint = min(data.oMi[joint].translation[2] for joint in range(1, model.njoints))
        report["body_below_ground"] = max(report["body_below_ground"], -lowest_joint)
        report["base_wrench"] = max(report["base_wrench"], np.abs(generalized[:6]).max())
        report["torque_excess"] = max(report["torque_excess"], (np.abs(generalized[6:]) - effort).max())
        if k + 1 < len(result.times):
            report["velocity_integration"] = max(report["velocity_integration"], np.abs(result.v[k + 1] - v - h * a).max())
            predicted = pin.integrate(model, q, result.v[k + 1] * h)
            report["configuration_integration"] = max(
                report["configuration_integration"], np.abs(pin.difference(model, predicted, result.q[k + 1])).max()
            )
    report["penetration"] = max(0.0, float(-heights.min()))
    report["slip"] = _max_slip(result)
    report = {key: float(value) for key, value in report.items()}
    report["passed"] = all(report[key] <= TOLERANCES[key] for key in TOLERANCES)
    return report


def _max_slip(result: Result) -> float:
    """Largest horizontal move of a contact point between two nodes it is in contact at."""
    slip = 0.0
    for k in range(len(result.times) - 1):
        both = result.in_contact[k] & result.in_contact[k + 1]
        if both.any():
            step = result.positions[k + 1, both, :2] - result.positions[k, both, :2]
            slip = max(slip, float(np.abs(step).max()))
    return slip


def accumulated_rotation(q: np.ndarray, axis: np.ndarray) -> float:
    """Sum over nodes of the relative rotation between consecutive bases about a world axis (rad).

    Summing log3(R_{k+1} R_k^T) . axis cannot wrap, so a full flip gives about
    +-2 pi and a jump that does not turn about 0.
    """
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    rotations = [pin.XYZQUATToSE3(qk[:7]).rotation for qk in q]
    return float(sum(pin.log3(r1 @ r0.T) @ axis for r0, r1 in zip(rotations, rotations[1:])))


def target_error(result: Result, target_q: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of the final base pose against the target."""
    final = pin.XYZQUATToSE3(result.q[-1][:7])
    target = pin.XYZQUATToSE3(target_q[:7])
    return float(np.linalg.norm(final.translation - target.translation)), float(
        np.linalg.norm(pin.log3(target.rotation.T @ final.rotation))
    )


def inverted_fraction(q: np.ndarray, first: int, last: int) -> float:
    """Share of nodes first..last at which the base is upside down (its z axis points below the horizontal)."""
    up = np.array([pin.XYZQUATToSE3(qk[:7]).rotation[2, 2] for qk in q[first : last + 1]])
    return float(np.mean(up < 0.0))


def task_outcome(result: Result, problem: Problem) -> tuple[bool, float | None, float | None]:
    """(task done, accumulated flip angle or None, inverted fraction or None).

    Done: converged and the target reached; for flips also a full turn (|angle| > pi);
    for an inverted phase (the handstand) also the base upside down at more than
    half of that phase's nodes.
    """
    position_error, rotation_error = target_error(result, problem.target_q)
    done = result.converged and position_error <= TARGET_TOLERANCE["position_m"] and rotation_error <= TARGET_TOLERANCE["rotation_rad"]
    angle = inverted = None
    if problem.flip_axis is not None:
        angle = accumulated_rotation(result.q, problem.flip_axis)
        done = done and abs(angle) > np.pi
    if problem.inverted_nodes is not None:
        inverted = inverted_fraction(result.q, *problem.inverted_nodes)
        done = done and inverted > 0.5
    return bool(done), angle, inverted
