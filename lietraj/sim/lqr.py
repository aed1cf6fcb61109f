"""Time-varying LQR along the plan (``--controller lqr``): the plan's torques plus state feedback,

    tau(t_i) = tau_plan(t_i) - K_i (x_i - x_plan(t_i)),

x = (MuJoCo's configuration difference to the plan's, velocity difference) (2 nv), at every control step i, each
joint's own velocity gain also run in its drive between two steps, on its own encoder (:meth:`LQRController.gains_at`).
The gains K_i come from the finite-horizon discrete Riccati recursion on MuJoCo's own linearisation of its step about
the plan (``mjd_transitionFD`` at the plan's state and torques, the control period's substeps chained), the plan's
contact schedule in it: only the points the plan holds at that time touch the ground (1 mm of contact margin, so
that a point on the ground at its plan height touches), the links not at all, and no joint limit. The costs are x^T Q x and
u^T R u per step, Q diagonal (:data:`STATE_WEIGHTS`: base position and rotation, joints, then their velocities),
R = :data:`TORQUE_WEIGHT` / tau_max^2 per joint, Q at the horizon's end too. The horizon runs to
``beyond_s`` past the plan's end, the reference holding its last node (:class:`~lietraj.sim.control.PlanReference`),
its last linearisation repeated :data:`TERMINAL_S` beyond; after it the last gains hold.

Why MuJoCo's linearisation, not Pinocchio's contact-constrained derivatives: it is the system the controller runs
on, soft contacts, substeps and implicit damping included. Why the plan's schedule, not MuJoCo's contacts: the gains
are computed once, before the run. The feedback knows the flight is coming: over the last stance before a take-off
it weighs the momentum the flight will keep (a take-off short of it cannot be made up in the air), which the
balance controller's task-space PD does not. Measured in docs/simulation.md.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
from scipy.linalg import solve

from ..result import Result
from ..robots import Robot
from .control import PlanReference
from .model import SimModel, plan_model, to_mujoco

#: Q's diagonal: per m of base position, rad of base rotation, rad (or m) of joint position, then per m/s, rad/s
#: and rad/s of their velocities (docs/simulation.md: how they were chosen, and "A late state": lower joint weights
#: that let the Go2's flips run on a state 2 ms late, and what they cost elsewhere).
STATE_WEIGHTS = {"base_position": 1e3, "base_rotation": 1e3, "joints": 1e2,
                 "base_linear_velocity": 10.0, "base_angular_velocity": 3.0, "joint_velocities": 1.0}
#: R = TORQUE_WEIGHT / tau_max^2 per joint: a torque at its limit costs as much as TORQUE_WEIGHT / 100 rad of
#: joint error.
TORQUE_WEIGHT = 30.0
#: A held point counts as touching in the linearisation only where the plan's normal force on it is at least this
#: share of the robot's weight over its points: a point the plan barely loads (the Go2 side-flip's crouch leans on
#: two feet, 0 to 5 N on the others) would otherwise be taken for one that can pull (with 0, the side-flip's seeds 1
#: and 2 tip over in the flight; with 0.05 all three seeds execute).
LOADED_SHARE = 0.05
#: m: the contact margin of the linearisation's contact spheres (a point at its plan height, on the ground, touches).
CONTACT_MARGIN = 1e-3
#: m: no contact sphere's distance to the ground may lie within this of the linearisation's margin (the finite
#: differences move a point by about 1e-6 m).
EDGE_M = 1e-5
#: s: how far past the plan's end the gains are computed (the simulation settles for as long: SETTLE_S).
BEYOND_S = 0.5
#: s: the horizon's last linearisation is repeated this long before the Riccati recursion ends, so that the last
#: gains, which hold after the horizon, are those of standing at the plan's end for a long time (within 2 % of
#: those with 6 s on the standing Go2), not those of a horizon about to end (pushed at 0.3 m/s, the standing Go2
#: then settled 2.8 cm and 0.14 rad off, with these 1.6 cm and 0.006 rad).
TERMINAL_S = 3.0


class LQRController:
    """The time-varying LQR of the module docstring on ``plan``: a controller ``(t, q, v, plan) -> tau``,
    its gains computed at construction for a control period ``dt`` (s) of ``substeps`` MuJoCo steps (the
    simulation's); ``state_weights`` override :data:`STATE_WEIGHTS`, ``torque_weight`` is :data:`TORQUE_WEIGHT`."""

    def __init__(self, plan: Result, robot: Robot, *, dt: float = 1e-3, substeps: int = 4,
                 state_weights: dict[str, float] | None = None, torque_weight: float = TORQUE_WEIGHT,
                 beyond_s: float = BEYOND_S):
        weights = {**STATE_WEIGHTS, **(state_weights or {})}
        if set(weights) != set(STATE_WEIGHTS) or not all(np.isfinite(w) and w > 0 for w in weights.values()):
            raise ValueError(f"the state weights must be positive, one each of {', '.join(STATE_WEIGHTS)}, got {state_weights}")
        if not (np.isfinite(torque_weight) and torque_weight > 0):
            raise ValueError(f"the torque weight must be positive, got {torque_weight}")
        model = robot.model
        effort = model.effortLimit[6:]
        if not np.all(np.isfinite(effort) & (effort > 0)):
            raise ValueError("the LQR controller scales its torque cost by the effort limits: every joint needs a positive one")
        self.reference, self.dt, self.nv = PlanReference(plan), dt, model.nv
        self.t0 = float(plan.grid.times[0])
        steps = int(round((float(plan.grid.times[-1]) - self.t0 + beyond_s) / dt)) + 1
        self.qpos, self.qvel, self.tau = self._reference(steps)
        self.sim = self._linearisation_model(plan, robot, dt / substeps)
        weight = robot.mass * np.linalg.norm(model.gravity.linear)
        self.loaded = self.reference.in_contact & (self.reference.forces[..., 2] >= LOADED_SHARE * weight / max(1, len(plan.contact_names)))
        nj = model.nv - 6
        q_diagonal = np.concatenate([np.full(n, weights[key]) for key, n in zip(STATE_WEIGHTS, (3, 3, nj, 3, 3, nj))])
        transitions = self._transitions(substeps)
        terminal = int(round(TERMINAL_S / dt))
        self.gains = riccati_gains(transitions + transitions[-1:] * terminal, np.diag(q_diagonal),
                                   np.diag(torque_weight / effort**2))[: len(transitions)]

    def _reference(self, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plan's MuJoCo qpos, qvel and torques at each control step."""
        qpos, qvel, tau = [], [], []
        for i in range(steps):
            t = self.t0 + i * self.dt
            joints, rates, torques = self.reference(t)
            placement, twist = self.reference.base(t)
            position, velocity = to_mujoco(np.r_[pin.SE3ToXYZQUAT(placement), joints], np.r_[twist, rates])
            qpos.append(position), qvel.append(velocity), tau.append(torques)
        return np.array(qpos), np.array(qvel), np.array(tau)

    @staticmethod
    def _linearisation_model(plan: Result, robot: Robot, timestep: float) -> SimModel:
        """The simulation's model, its links kept off the ground, its contact spheres given CONTACT_MARGIN and its
        joints' limits off: a plan may hold a joint on its limit (the Go2 back-flip's front calves over the flight),
        where the finite differences see the limit's constraint switch on and off and the gains, taken from them,
        swung that calf at 6 times its speed limit in MuJoCo."""
        sim = plan_model(plan, robot, timestep)
        sim.model.geom_contype[sim.link_geoms] = 0
        sim.model.geom_margin[sim.contact_geoms] = CONTACT_MARGIN
        sim.model.jnt_limited[:] = 0
        return sim

    def _transitions(self, substeps: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """(A_i, B_i) of each control period: MuJoCo's step linearised at the plan's state and torques, the plan's
        contacts on, chained over the period's ``substeps`` with the torque held."""
        m, data, nv = self.sim.model, mujoco.MjData(self.sim.model), self.nv
        n, nu = 2 * nv, nv - 6
        step_a, step_b = np.zeros((n, n)), np.zeros((n, nu))
        transitions = []
        for i in range(len(self.tau)):
            k = self.reference.node(self.t0 + i * self.dt)
            m.geom_contype[self.sim.contact_geoms] = self.loaded[k]
            data.qpos[:], data.qvel[:], data.ctrl[:] = self.qpos[i], self.qvel[i], self.tau[i]
            self._clear_margin(data)
            mujoco.mj_forward(m, data)
            mujoco.mjd_transitionFD(m, data, 1e-6, True, step_a, step_b, None, None)
            a, b = np.eye(n), np.zeros((n, nu))
            for _ in range(substeps):
                a, b = step_a @ a, step_a @ b + step_b
            transitions.append((a, b))
        return transitions

    def _clear_margin(self, data: mujoco.MjData) -> None:
        """Set the contact spheres' margin, from CONTACT_MARGIN up in steps of 2 EDGE_M, to one that no sphere's
        distance to the ground lies within EDGE_M of, at data's state: there the finite differences would see the
        contact switch on and off (a Go2 front flip's foot 0.1 um from the margin, at its touch-down, gave a
        transition with entries of 3e13 and the Riccati recursion broke down)."""
        m, geoms, margin = self.sim.model, self.sim.contact_geoms, CONTACT_MARGIN
        while True:
            counts = set()
            for edge in (-EDGE_M, EDGE_M):
                m.geom_margin[geoms] = margin + edge
                mujoco.mj_kinematics(m, data)
                mujoco.mj_collision(m, data)  # the contacts alone: the caller's mj_forward does the rest
                counts.add(data.ncon)
            if len(counts) == 1:
                break
            margin += 2 * EDGE_M
        m.geom_margin[geoms] = margin

    def stated_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per joint as the report states them: each joint's own entries of K at the first step
        (N m / rad, N m s / rad)."""
        nj = self.nv - 6
        joints = np.arange(nj)
        return self.gains[0][joints, 6 + joints], self.gains[0][joints, self.nv + 6 + joints]

    def gains_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The drives' PD at t: no stiffness, each joint's own velocity gain in K (0 where it is negative), so that
        the fastest loops, a calf's damping (445 /s of the Go2's, over its inertia), act on the joint's encoder at
        once, not on a late state: with the torque held over each control period instead, 2 ms of sensing delay put
        a Go2 hop's calf at 1.36 times its speed limit and every perturbed g1-stairs fell (docs/simulation.md)."""
        joints = np.arange(self.nv - 6)
        return np.zeros(self.nv - 6), np.maximum(self.gains[self._step(t)][joints, self.nv + 6 + joints], 0.0)

    def _step(self, t: float) -> int:
        """The control step of time t, within the computed gains."""
        return min(max(int(round((t - self.t0) / self.dt)), 0), len(self.gains) - 1)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, plan: Result) -> np.ndarray:
        i = self._step(t)
        qpos, qvel = to_mujoco(q, v)
        error = np.zeros(2 * self.nv)
        mujoco.mj_differentiatePos(self.sim.model, error[: self.nv], 1.0, self.qpos[i], qpos)
        error[self.nv:] = qvel - self.qvel[i]
        return self.tau[i] - self.gains[i] @ error


def riccati_gains(transitions: list[tuple[np.ndarray, np.ndarray]], Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The finite-horizon LQR gains K_i (steps, nu, n) of x_{i+1} = A_i x_i + B_i u_i, u_i = -K_i x_i, minimising
    sum_i x_i^T Q x_i + u_i^T R u_i with x^T Q x at the horizon's end: backwards from P = Q,
    K_i = (R + B_i^T P B_i)^-1 B_i^T P A_i and P <- Q + A_i^T P (A_i - B_i K_i)."""
    n, nu = transitions[0][1].shape
    gains, P = np.zeros((len(transitions), nu, n)), Q.copy()
    for i in range(len(transitions) - 1, -1, -1):
        a, b = transitions[i]
        pb = P @ b
        gains[i] = solve(R + b.T @ pb, pb.T @ a, assume_a="pos")
        P = Q + a.T @ P @ (a - b @ gains[i])
        P = 0.5 * (P + P.T)
    return gains
