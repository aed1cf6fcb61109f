"""The outcome of one solve, in Pinocchio format, independent of the representation.

Plain data: reading and writing result files is :mod:`lietraj.io`'s (which imports this module, not the
reverse).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .phases import TimeGrid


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
    * ``in_contact`` (N+1, P) bool, the contact schedule;
    * ``start_q``, ``target_q`` (nq,) the problem's boundary configurations (None if unknown).

    ``friction_coefficient`` and ``force_limit`` (N) are the problem's mu and bound on each
    contact force's norm, which :func:`lietraj.verify` checks against (None: the study's defaults);
    ``dynamics`` the velocity the plan's node dynamics use (:data:`lietraj.problem.DYNAMICS_FORMS`;
    None: ``node``), in which the verifier reads its node checks.
    ``contact_frames`` maps each contact point to [parent frame, [x, y, z] offset in it] and
    ``robot_urdf`` is the robot's URDF path: with them ``lietraj verify`` rebuilds a robot of your own.
    ``robot_spec`` is the robot's :attr:`~lietraj.robots.Robot.spec` (URDF, package folder, contact
    points, stance, locked joints), from which ``show``, ``plot``, ``export`` and ``verify`` rebuild it.
    Their paths are this install's in memory, portable in files (:func:`lietraj.io.robot_paths`).

    ``terrain`` is the ground's description (:meth:`lietraj.terrain.Terrain.to_dict`; None: flat
    ground), which the verifier, the player and the plots read with :meth:`Terrain.from_dict`.
    ``phase_durations`` (s) are the durations of the problem's phases, those it chose where a phase's
    duration was a decision (None: not recorded).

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
    friction_coefficient: float | None = None
    force_limit: float | None = None
    dynamics: str | None = None
    integration: str | None = None
    start_q: np.ndarray | None = None
    target_q: np.ndarray | None = None
    contact_frames: dict[str, list] | None = None
    robot_urdf: str | None = None
    robot_spec: dict[str, Any] | None = None
    terrain: dict[str, Any] | None = None
    phase_durations: list[float] | None = None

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
    def grid(self) -> TimeGrid:
        """The plan's clock (:class:`~lietraj.phases.TimeGrid`): its steps, each node's hold, the node at a time."""
        return TimeGrid(self.times)

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0])
