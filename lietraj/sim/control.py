"""The plan as a reference, and the joint tracking controller (``--controller track``).

The plan is read as the verifier reads it (:mod:`lietraj.verify`, the centred hold, on the plan's
clock :class:`~lietraj.phases.TimeGrid`): node k's torques and acceleration act over its hold,
t_k - h_{k-1}/2 .. t_k + h_k/2, and over it the joints move as s_k + e v_k + e^2 / 2 a_k (e the
time since the hold started, s_k = q_{k-1} + h_{k-1}/2 v_k their position there, the middle of
Euler's interval before the node), which passes through the plan's nodes to O(h^2). The velocity is
continuous (v_k + H_k a_k = v_{k+1}, H_k the hold); the position too where the steps are equal, and
where they change it steps by H_k a_k (h_k - h_{k-1}) / 4, as the verifier's flight replay restarts
each hold from its interval middle. Past the plan's end the reference holds the last node (its
torques, zero velocity).

A controller is any callable ``(t, q, v, plan) -> tau``: time in s, Pinocchio's q (nq,) and v (nv,),
the plan (a :class:`~lietraj.Result`), and the joint torques (nv - 6,) to apply. A controller may
have a method ``gains_at(t) -> (kp, kd)``, each (nv - 6,), its joint PD gains: MuJoCo then runs that
PD in the drives, updating the torque at each of its steps between two control steps (the damping
implicitly), as a motor drive does between two commands of its controller: the torque is tau at the
state the controller was given and follows the joint's own encoder from there, so a sensing delay
(:class:`~lietraj.sim.perturbation.Perturbation`) slows the controller, not the drive. The motor force, PD
included, is clipped at the effort limit; the simulation counts the clipping.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..result import Result
from ..robots import Robot

#: Hz, the default bandwidth of the joint PD loops (each joint's error decays at 2 pi times this).
PD_FREQUENCY_HZ = 10.0
#: The default damping ratio of the joint PD loops (critically damped).
PD_DAMPING_RATIO = 1.0


class PlanReference:
    """The plan's joint positions, velocities, accelerations and torques, its base motion and its contact
    forces at any time (module docstring); the base moves over node k's hold as
    M_{k-1} exp(s) with s = (h_{k-1}/2 + e) v_k + e^2 / 2 a_k, Pinocchio's free-flyer integration."""

    def __init__(self, plan: Result):
        self.grid = grid = plan.grid
        self.n = len(grid.times)
        plan_q, plan_v = np.asarray(plan.q, dtype=float), np.asarray(plan.v, dtype=float)
        joints, rates = plan_q[:, 7:], plan_v[:, 6:]
        before = np.vstack([joints[:1] - grid.steps[0] * rates[:1], joints[:-1]])  # node 0 as if reached at v_0
        self.start = before + 0.5 * grid.steps_before[:, None] * rates  # the joints where each hold starts
        self.rates, self.accelerations, self.tau = rates, np.asarray(plan.a)[:, 6:], np.asarray(plan.tau)
        self.final = joints[-1]
        self.base_q, self.base_v, self.base_a = plan_q[:, :7], plan_v[:, :6], np.asarray(plan.a, dtype=float)[:, :6]
        self.forces, self.in_contact = np.asarray(plan.forces, dtype=float), np.asarray(plan.in_contact, dtype=bool)

    def node(self, t: float) -> int:
        """The node whose hold holds time t (the last one past the plan's end)."""
        return self.grid.node_at(t)

    def past_end(self, t: float) -> bool:
        """Whether t is past the plan's last node (the reference holds it)."""
        return self.grid.past_end(t)

    def elapsed(self, t: float, k: int) -> float:
        """e, the time since node k's hold began (t_k - h_{k-1}/2)."""
        return self.grid.elapsed(t, k)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(joint positions, velocities, torques), each (nv - 6,), at time t."""
        if self.past_end(t):
            return self.final, np.zeros_like(self.final), self.tau[-1]
        k = self.node(t)
        e, a = self.elapsed(t, k), self.accelerations[k]
        return self.start[k] + e * self.rates[k] + 0.5 * e**2 * a, self.rates[k] + e * a, self.tau[k]

    def acceleration(self, t: float) -> np.ndarray:
        """(nv,) the plan's generalized acceleration at time t (zero past the plan's end)."""
        if self.past_end(t):
            return np.zeros(6 + self.final.size)
        k = self.node(t)
        return np.r_[self.base_a[k], self.accelerations[k]]

    def base(self, t: float) -> tuple[pin.SE3, np.ndarray]:
        """(the base's placement, its body velocity (6,) in Pinocchio's convention) at time t."""
        if self.past_end(t):
            return pin.XYZQUATToSE3(self.base_q[-1]), np.zeros(6)
        k = self.node(t)
        e, v, a = self.elapsed(t, k), self.base_v[k], self.base_a[k]
        h = self.grid.steps_before[k]
        start = pin.XYZQUATToSE3(self.base_q[k - 1]) if k else pin.XYZQUATToSE3(self.base_q[0]) * pin.exp6(-h * v)
        return start * pin.exp6((0.5 * h + e) * v + 0.5 * e**2 * a), v + e * a

    def contacts(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(the planned contact schedule (P,) bool, the planned world-frame forces (P, 3)) over t's hold."""
        k = self.node(t)
        return self.in_contact[k], self.forces[k]


def joint_inertia(model: pin.Model, q: np.ndarray, contact_jacobian: np.ndarray | None = None) -> np.ndarray:
    """(nv - 6,) the inertia each joint's torque moves (kg m^2 or kg): 1 / C_jj, with C the inverse
    inertia of the free-floating robot, M^-1, or with its contact points held (``contact_jacobian``
    (3P, nv), their stacked Jacobians), M^-1 - M^-1 J^T (J M^-1 J^T)^+ J M^-1.

    Why held: a stance ankle moves the whole robot, not only its foot (G1's ankle pitch at the stance:
    0.70 kg m^2 held, 0.0024 free); gains scaled by the free inertia leave a standing G1 falling, gains
    scaled by the held one make a leg in flight stiff (a Go2 hop lands bouncing).
    """
    inertia = pin.crba(model, model.createData(), q)
    inverse = np.linalg.inv(np.triu(inertia) + np.triu(inertia, 1).T)
    if contact_jacobian is not None and len(contact_jacobian):
        moved = inverse @ contact_jacobian.T
        inverse = inverse - moved @ np.linalg.pinv(contact_jacobian @ moved) @ moved.T
    return 1.0 / np.maximum(np.diag(inverse)[6:], 1e-12)


class TrackingController:
    """Feed-forward of the plan's torques plus joint PD on the plan's joint motion:
    tau = tau_plan + kp (s_plan - s) + kd (ds_plan - ds).

    ``kp`` and ``kd`` are per joint (nv - 6,) or per node and joint (N + 1, nv - 6), node k's over its
    hold. :meth:`scaled` makes them kp = m (2 pi f)^2 and kd = 2 zeta m (2 pi f), with m the inertia
    each joint moves at node k with node k's contacts held (:func:`joint_inertia`): each joint, taken
    alone, tracks with bandwidth f and damping ratio zeta, in stance and in flight alike. The gains are
    also run in the drives between control steps (:meth:`gains_at`, :func:`lietraj.sim.model.set_gains`).
    """

    def __init__(self, plan: Result, kp: np.ndarray, kd: np.ndarray):
        self.reference = PlanReference(plan)
        shape = (self.reference.n, self.reference.final.size)
        try:
            self.kp, self.kd = (np.broadcast_to(np.asarray(g, dtype=float), shape) for g in (kp, kd))
        except ValueError:
            raise ValueError(f"gains must have one value per joint ({shape[1]}) or per node and joint {shape}, "
                             f"got {np.shape(kp)} and {np.shape(kd)}") from None
        if not (np.all(np.isfinite(self.kp)) and np.all(self.kp > 0) and np.all(np.isfinite(self.kd)) and np.all(self.kd > 0)):
            raise ValueError("the PD gains must be positive")

    @classmethod
    def scaled(cls, plan: Result, robot: Robot, frequency_hz: float = PD_FREQUENCY_HZ,
               damping_ratio: float = PD_DAMPING_RATIO) -> TrackingController:
        """Gains scaled by the inertia each joint moves at each node, that node's contacts held (class docstring)."""
        if not (np.isfinite(frequency_hz) and frequency_hz > 0 and np.isfinite(damping_ratio) and damping_ratio > 0):
            raise ValueError(f"the PD frequency and damping ratio must be positive, got {frequency_hz} and {damping_ratio}")
        model, data = robot.model, robot.model.createData()
        frames = [robot.frame_id(name) for name in plan.contact_names]
        inertia = np.zeros((len(plan.q), model.nv - 6))
        for k, (q, touching) in enumerate(zip(np.asarray(plan.q, dtype=float), np.asarray(plan.in_contact, dtype=bool))):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            held = [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f, c in zip(frames, touching) if c]
            inertia[k] = joint_inertia(model, q, np.array(held).reshape(-1, model.nv))
        omega = 2 * np.pi * frequency_hz
        return cls(plan, inertia * omega**2, 2 * damping_ratio * inertia * omega)

    def stated_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per joint at the first node (N m / rad, N m s / rad), as the report states them."""
        return self.kp[0], self.kd[0]

    def gains_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd), each (nv - 6,), at time t."""
        k = self.reference.node(t)
        return self.kp[k], self.kd[k]

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, plan: Result) -> np.ndarray:
        position, rate, tau = self.reference(t)
        kp, kd = self.gains_at(t)
        return tau + kp * (position - q[7:]) + kd * (rate - v[6:])
