"""Whether the motion did the task: the target reached, a flip's full turn, the base upside down."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..problem import Problem
from ..result import Result
from .boundaries import target_error
from .tolerances import TARGET_TOLERANCE


def rotation_sum(q: np.ndarray) -> np.ndarray:
    """(3,) the sum over nodes of the relative rotation vectors between consecutive bases, log3(R_{k+1} R_k^T),
    in the world frame (rad): a flip's turn and its axis; the part off the flip axis measures how far
    the turn strays from it (a twisting flip's is large)."""
    rotations = [pin.XYZQUATToSE3(qk[:7]).rotation for qk in q]
    return np.sum([pin.log3(r1 @ r0.T) for r0, r1 in zip(rotations, rotations[1:])], axis=0)


def accumulated_rotation(q: np.ndarray, axis: np.ndarray) -> float:
    """:func:`rotation_sum` about a world axis (rad): summing cannot wrap, so a full flip gives about
    +-2 pi and a jump that does not turn about 0."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return float(rotation_sum(q) @ axis)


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
