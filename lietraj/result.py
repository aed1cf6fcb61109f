"""The outcome of one solve, in Pinocchio format, independent of the representation."""

from __future__ import annotations

import os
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

    ``joint_limits`` holds the robot's limit overrides (:func:`lietraj.robots.with_joint_limits`), so
    that ``load_robot(result.robot, result.joint_limits)`` gives the model it was planned for.
    ``diagnostics`` maps each of the representation's chart diagnostics
    (:meth:`lietraj.representations.Representation.diagnostics`) to its worst-node value at every
    Ipopt iteration (iteration 0 first); ``final_diagnostics`` holds them at the returned point.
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
    joint_limits: dict[str, dict[str, float]] = field(default_factory=dict)
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)
    final_diagnostics: dict[str, float] = field(default_factory=dict)

    def worst_diagnostics(self, worse: dict[str, str]) -> dict[str, tuple[float, int]]:
        """Each diagnostic's worst value over the iterations and the first iteration that reached it
        (``worse`` gives each figure's direction, as :attr:`Representation.diagnostic_worse`)."""
        out = {}
        for name, values in self.diagnostics.items():
            values = np.asarray(values, dtype=float)
            if values.size:
                i = int(np.argmax(values) if worse[name] == "max" else np.argmin(values))
                out[name] = (float(values[i]), i)
        return out

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0])

    def save(self, path: str | os.PathLike) -> None:
        """Write this result to one ``.npz`` file (see :func:`lietraj.io.save_result`)."""
        from .io import save_result

        save_result(self, path)
