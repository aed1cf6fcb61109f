"""The outcome of one solve, in Pinocchio format, independent of the representation.

Plain data: reading and writing result files is :mod:`lietraj.io`'s (which imports this module, not the
reverse).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Result:
    """A solved (or failed) trajectory and the solve's statistics.

    Arrays, with N + 1 nodes and P contact points (``contact_names``):

    * ``times`` (N+1,) node times in seconds;
    * ``q`` (N+1, nq) Pinocchio configurations (quaternion x, y, z, w);
    * ``v``, ``a`` (N+1, nv) generalized velocity (base body twist first) and acceleration;
    * ``tau`` (N+1, nv - 6) joint torques from inverse dynamics;
    * ``forces``, ``positions`` (N+1, P, 3) world-frame contact force and contact-point
      position (zero force where a point is not in contact);
    * ``in_contact`` (N+1, P) bool, the contact schedule.
    """

    task: str
    robot: str
    representation: str
    status: int
    message: str
    converged: bool
    iterations: int
    obj_evals: int
    grad_evals: int
    con_evals: int
    jac_evals: int
    cost: float
    constraint_violation: float
    wall_time_s: float
    callback_time_s: float
    n_nodes: int
    n_variables: int
    n_constraints: int
    jac_nnz: int
    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    contact_names: tuple[str, ...]
    forces: np.ndarray
    positions: np.ndarray
    in_contact: np.ndarray
    decision: np.ndarray
    options: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False
    task_done: bool | None = None
    flip_angle_rad: float | None = None
    inverted_fraction: float | None = None
    verify: dict[str, float] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0])
