"""The plan as a tracking reference, and the default tracking controller.

The plan is read as the verifier reads it (:mod:`lietraj.verify`, the centred hold): node k's
torques and acceleration act over t_k +- h/2, and over that interval the joints move as
s_k + e v_k + e^2 / 2 a_k (e the time since t_k - h/2, s_k = q_{k-1} + h/2 v_k their position
there), which passes through the plan's nodes to O(h^2) and is continuous with its velocity.
Past the plan's end the reference holds the last node (its torques, zero velocity).

A controller is any callable ``(t, q, v, plan) -> tau``: time in s, Pinocchio's q (nq,) and v (nv,),
the plan (a :class:`~lietraj.Result`), and the joint torques (nv - 6,) to apply; the simulation
clips them at the effort limits and counts the clipping.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..result import Result

#: Hz, the default bandwidth of the joint PD loops (each joint's error decays at 2 pi times this).
PD_FREQUENCY_HZ = 10.0
#: The default damping ratio of the joint PD loops (critically damped).
PD_DAMPING_RATIO = 1.0


class PlanReference:
    """The plan's joint positions, velocities and torques at any time (module docstring)."""

    def __init__(self, plan: Result):
        times = np.asarray(plan.times, dtype=float)
        self.t0, self.h, self.n = float(times[0]), float(np.mean(np.diff(times))), len(times)
        joints, rates = np.asarray(plan.q)[:, 7:], np.asarray(plan.v)[:, 6:]
        before = np.vstack([joints[:1] - self.h * rates[:1], joints[:-1]])  # node 0 as if reached at v_0
        self.start = before + 0.5 * self.h * rates  # the joints at t_k - h/2
        self.rates, self.accelerations, self.tau = rates, np.asarray(plan.a)[:, 6:], np.asarray(plan.tau)
        self.final = joints[-1]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(joint positions, velocities, torques), each (nv - 6,), at time t."""
        if t - self.t0 >= (self.n - 1) * self.h:
            return self.final, np.zeros_like(self.final), self.tau[-1]
        elapsed = max(t - self.t0, 0.0) + 0.5 * self.h
        k = int(elapsed // self.h)
        e = elapsed - k * self.h
        a = self.accelerations[k]
        return self.start[k] + e * self.rates[k] + 0.5 * e**2 * a, self.rates[k] + e * a, self.tau[k]


def joint_inertia(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """(nv - 6,) each joint's inertia as the free-floating robot sees it, 1 / (M(q)^-1)_jj (kg m^2 or kg).

    Smaller than M_jj (the base gives way): gains scaled by M_jj make an explicit 1 kHz loop unstable
    where M_jj is over 16 times this (Talos's torso yaw at the stance: 16.8); scaled by this, every
    joint's loop, taken alone, is stable for 2 zeta (2 pi f) dt < 2, and contacts only add inertia.
    """
    inertia = pin.crba(model, model.createData(), q)
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    return 1.0 / np.diag(np.linalg.inv(inertia))[6:]


class TrackingController:
    """Feed-forward of the plan's torques plus joint PD on the plan's joint motion:
    tau = tau_plan + kp (s_plan - s) + kd (ds_plan - ds).

    ``kp`` and ``kd`` (nv - 6,) are per joint; :meth:`scaled` makes them kp = m (2 pi f)^2 and
    kd = 2 zeta m (2 pi f), with m the joint's inertia in the plan's first configuration as the
    free-floating robot sees it (:func:`joint_inertia`), so that each joint, taken alone in flight,
    tracks with bandwidth f and damping ratio zeta (in contact, more slowly).
    """

    def __init__(self, plan: Result, kp: np.ndarray, kd: np.ndarray):
        self.reference = PlanReference(plan)
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        size = self.reference.final.shape
        if self.kp.shape != size or self.kd.shape != size:
            raise ValueError(f"gains must have one value per joint ({size[0]}), got {self.kp.shape} and {self.kd.shape}")
        if not (np.all(np.isfinite(self.kp)) and np.all(self.kp > 0) and np.all(np.isfinite(self.kd)) and np.all(self.kd > 0)):
            raise ValueError("the PD gains must be positive")

    @classmethod
    def scaled(cls, plan: Result, model: pin.Model, frequency_hz: float = PD_FREQUENCY_HZ,
               damping_ratio: float = PD_DAMPING_RATIO) -> TrackingController:
        """Gains scaled by each joint's inertia at the plan's first configuration (class docstring)."""
        if not (np.isfinite(frequency_hz) and frequency_hz > 0 and np.isfinite(damping_ratio) and damping_ratio > 0):
            raise ValueError(f"the PD frequency and damping ratio must be positive, got {frequency_hz} and {damping_ratio}")
        inertia = joint_inertia(model, np.asarray(plan.q[0], dtype=float))
        omega = 2 * np.pi * frequency_hz
        return cls(plan, inertia * omega**2, 2 * damping_ratio * inertia * omega)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, plan: Result) -> np.ndarray:
        position, rate, tau = self.reference(t)
        return tau + self.kp * (position - q[7:]) + self.kd * (rate - v[6:])
