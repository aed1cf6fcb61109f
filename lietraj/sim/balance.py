"""A whole-body balance controller: task-space inverse dynamics on the plan's contacts (docs/simulation.md).

At each control step, over the contact points the plan has in contact then (not only those MuJoCo has
touching: docs/simulation.md), it solves for the generalized acceleration a (nv,) and the held points' world-frame forces
f (3P,)

    min  w_h |W f - dh*|^2 + w_b |a_b - a_b*|^2 + w_j |a_j - a_j*|^2 + w_f |f - f_plan|^2 / m^2
         + w_s |J_s a + dJ_s v - a_s*|^2 + w_t |a_b,rot - a_b,rot*|^2 (in flight) + w_r |(a, f / m)|^2
    s.t. M_b a + h_b = J_b^T f                 the floating base's rows of the dynamics
         J a + dJ v = -k_c J v                  the held points stop (k_c = 2 zeta omega)
         f_z >= min(s m g / P, f_z,plan), f_t in the octagon inscribed in MuJoCo's cone |f_t| <= mu f_z
         |M_j a + h_j - J_j^T f| <= tau_max     every joint's torque limits (in stance where they can hold)
         |v_j + a_j T| <= v_max                 every joint's speed limits (T :data:`SPEED_HORIZON_S`)

with W f the held forces' wrench about the CoM (the centroidal momentum's rate, gravity aside) and dh* the
plan's wrench plus PD on the CoM and the momentum; a_b* = a_plan + omega^2 log(M^-1 M_plan) + 2 zeta omega
(v_plan - v) the base's SE(3) PD (the plan's velocity and acceleration carried into the base frame); a_j*
the same PD on the plan's joints (the base's and the support joints' tasks nearly off over the last hold before
a take-off, :data:`TAKE_OFF_SHARE`, the other joints' at :data:`TAKE_OFF_SHARE_OTHERS`); a_s* the world-frame PD of
the unheld points the plan lands later (swing feet, feet in flight) to the plan's own (:data:`SWING_FREQUENCY_HZ`);
m the robot's mass, s :data:`LEAST_FORCE` (:data:`FLAT_FOOT_LEAST_FORCE` for a corner of a flat foot). It applies
tau = M_j a + h_j - J_j^T f. In flight there are no forces: the same problem is computed-torque joint tracking
and landing-point tracking under the free-floating dynamics, and the base's rotation task w_t: its momentum fixed,
the base still turns as the joints move, and the task moves them to bring it to the plan's (a take-off short of the
plan's spin lands later than planned; docs/simulation.md). The support
joints are those between the base and the points the plan ever holds (the legs of a walk, the arms too in a
handstand). In stance, where the other joints' torque limits cannot hold with the rest, they are left to MuJoCo's
clipping (a wrist's limit stopped the hopscotch's push), then the speed limits, then the support joints' torque
limits, then the friction cones. In flight and over the last hold before a take-off every joint's torque limit is
kept (a clipped arm is whipped about by the legs: the big jump's wrists at 180 rad/s), the other joints' tasks
relaxed there too: the G1's push needs its upper body to move otherwise than planned, and its waist, held to the
plan, was clipped (docs/simulation.md, "The G1"). A point the plan lands over the current hold is held once it is
within :data:`TOUCH_DOWN_HEIGHT_M` of the ground; until then the swing task aims it :data:`TOUCH_DOWN_PRESS_M`
below (docs/simulation.md). The inequalities are solved exactly (null space of the equalities, then Lawson and
Hanson's least-distance problem by NNLS).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.optimize import nnls

from ..result import Result
from ..robots import Robot
from .control import PD_DAMPING_RATIO, PlanReference, TrackingController
from .model import plan_terrain

#: Hz, the default bandwidth of the base's and the joints' acceleration PD on a robot whose centre of mass stands at
#: most :data:`PENDULUM_HEIGHT_M` high; a taller robot's is slower (:func:`default_frequency`).
BALANCE_FREQUENCY_HZ = 5.0
#: m, the standing height of the centre of mass above which the PD slows with the pendulum frequency sqrt(g / h): at
#: 0.3 m the Go2 (0.29 m) and the Solo-12 keep 5 Hz, at 3.5 Hz the Go2's and the Solo-12's flips had a link on the
#: ground after their landings; the G1 (0.61 m) gets 3.5 Hz and the Talos (0.89 m) 2.9 Hz (docs/simulation.md).
PENDULUM_HEIGHT_M = 0.3
#: The default weights (module docstring).
WEIGHTS = {"momentum": 1.0, "base": 1.0, "joints": 0.1, "forces": 0.1, "swing": 1.0, "flight_turn": 1.0, "regularisation": 1e-6}
#: Hz, the bandwidth of the unheld points' world-frame PD (the points the plan lands later).
SWING_FREQUENCY_HZ = 10.0
#: Sides of the polygon inscribed in MuJoCo's elliptic friction cone (8: within 8 % of it, and holding a force
#: along x or y up to 0.92 mu f_z, which the plan's pyramid allows up to mu f_z).
CONE_SIDES = 8
#: The least normal force of each held point, as a share of the robot's weight over the held points: keeps the
#: centre of pressure off a foot's edge, about which it would roll. Never more than the plan's own force there: a
#: plan that leans on two feet (the Go2 side-flip's crouch, 5 N on the others) cannot be followed with 11 N on each.
LEAST_FORCE = 0.3
#: The same share for a corner of a flat foot (a contact group of more than one point): lower, so that the centre
#: of pressure can move over the foot. At 0.3 a 0.2 m/s forward push 0.5 s before the G1 back-flip's take-off was
#: never slowed (the corners' least forces bound) and it fell after the landing; at 0.1 it executes, and so do 19
#: of 20 perturbed trials (15 at 0.3, 17 at 0). On point feet 0.1 let the Go2 gap jump fall (docs/simulation.md).
FLAT_FOOT_LEAST_FORCE = 0.1
#: The base's and the support joints' task weights over the last hold before a take-off, as a share of their own:
#: there the plan's accelerations lift the feet it still pushes with, which held feet cannot follow.
TAKE_OFF_SHARE = 7e-5
#: The other joints' task weights over that hold, as a share of their own; every joint's torque limit is then a row,
#: as in flight. The plan's push is within the limits with held feet only if the upper body moves otherwise than
#: planned: held to its plan, the G1's waist was asked for 140 to 840 N m (limit 50) and clipped (docs/simulation.md).
TAKE_OFF_SHARE_OTHERS = 1e-3

# -- joint speed limits (rows |v_j + a_j T| <= SPEED_SHARE vmax_j, every joint, in stance and in flight) --
#: s, the horizon T over which the joints' accelerations may carry their speeds (a few control periods).
SPEED_HORIZON_S = 0.005
#: The share of each joint's velocity limit (the URDF's) its speed is held to.
SPEED_SHARE = 1.0
#: m, the height above the ground within which a point the plan lands over the current hold is held (touch-down
#: on the event, not on the clock): 0.5 mm, within MuJoCo's soft contact.
TOUCH_DOWN_HEIGHT_M = 5e-4
#: m, how far below the ground the swing task aims a point the plan has landed that has not touched yet: it lands
#: rather than creeping down at the swing PD's pace (the walk's touch-downs 98 ms late at 0, 66 at 1 cm, 39 at 2).
TOUCH_DOWN_PRESS_M = 0.02


def least_squares(cost: np.ndarray, target: np.ndarray, equality: np.ndarray, value: np.ndarray,
                  inequality: np.ndarray, bound: np.ndarray) -> np.ndarray | None:
    """argmin |cost x - target|^2 subject to equality x = value (in the least-squares sense where the rows
    are inconsistent) and inequality x >= bound (None if they cannot hold). ``cost`` restricted to the
    equalities' null space must have full column rank (a regularisation gives it)."""
    x0 = np.linalg.lstsq(equality, value, rcond=None)[0] if len(equality) else np.zeros(cost.shape[1])
    if len(equality):
        _, s, vt = np.linalg.svd(equality)
        basis = vt[int(np.sum(s > 1e-9 * s[0])):].T
    else:
        basis = np.eye(cost.shape[1])
    q, r = np.linalg.qr(cost @ basis)
    projected = q.T @ (target - cost @ x0)
    x = x0 + basis @ np.linalg.solve(r, projected)
    slack = inequality @ x - bound
    if not len(bound) or slack.min() >= -1e-9:
        return x
    # u = r y - projected: min |u| s.t. (inequality basis r^-1) u >= -slack (least distance, by NNLS)
    back = basis @ np.linalg.inv(r)
    rows = inequality @ back
    system = np.vstack([rows.T, -slack])
    unit = np.zeros(len(system))
    unit[-1] = 1.0
    w, _ = nnls(system, unit, maxiter=20 * system.shape[1])
    residual = system @ w - unit
    if abs(residual[-1]) < 1e-12:
        return None  # infeasible
    return x + back @ (-residual[:-1] / residual[-1])


class BalanceController:
    """Task-space inverse dynamics on the plan (module docstring): a controller ``(t, q, v, plan) -> tau``.

    ``frequency_hz`` (None: :func:`default_frequency`) and ``damping_ratio`` set the base's and the joints'
    acceleration PD; ``weights`` override :data:`WEIGHTS`; ``least_force`` and ``flat_foot_least_force`` are
    :data:`LEAST_FORCE`'s and :data:`FLAT_FOOT_LEAST_FORCE`'s shares. With ``drive_pd`` the drives also run
    :class:`TrackingController`'s default gains between control steps (:meth:`gains_at`; off by default: with
    them the walk falls at 4.3 s, without them it executes, docs/simulation.md).
    """

    def __init__(self, plan: Result, robot: Robot, *, frequency_hz: float | None = None,
                 damping_ratio: float = PD_DAMPING_RATIO, weights: dict[str, float] | None = None,
                 drive_pd: bool = False, least_force: float = LEAST_FORCE,
                 flat_foot_least_force: float = FLAT_FOOT_LEAST_FORCE):
        if frequency_hz is None:
            frequency_hz = default_frequency(plan, robot)
        if not (np.isfinite(frequency_hz) and frequency_hz > 0 and np.isfinite(damping_ratio) and damping_ratio > 0):
            raise ValueError(f"the PD frequency and damping ratio must be positive, got {frequency_hz} and {damping_ratio}")
        if not all(np.isfinite(share) and 0 <= share < 1 for share in (least_force, flat_foot_least_force)):
            raise ValueError(f"the least force shares must be in [0, 1), got {least_force} and {flat_foot_least_force}")
        self.weights = {**WEIGHTS, **(weights or {})}
        if not all(np.isfinite(w) and w > 0 for w in self.weights.values()) or set(self.weights) != set(WEIGHTS):
            raise ValueError(f"the weights must be positive, one each of {', '.join(WEIGHTS)}, got {weights}")
        omega = 2 * np.pi * frequency_hz
        self.kp, self.kd = omega**2, 2 * damping_ratio * omega
        swing = 2 * np.pi * SWING_FREQUENCY_HZ
        self.swing_kp, self.swing_kd = swing**2, 2 * damping_ratio * swing
        self.model, self.data = robot.model, robot.model.createData()
        self.reference = PlanReference(plan)
        self.frames = [robot.frame_id(name) for name in plan.contact_names]
        flat = {name for names in robot.contact_groups.values() if len(names) > 1 for name in names}
        self.least_force = np.array([flat_foot_least_force if name in flat else least_force for name in plan.contact_names])
        self.terrain = plan_terrain(plan)
        self.mass = robot.mass
        self.effort = self.model.effortLimit[6:]
        self.speed_limit = np.where(np.isfinite(self.model.velocityLimit[6:]), self.model.velocityLimit[6:], 0.0)
        later = np.asarray(plan.in_contact, dtype=bool)[::-1]
        self.lands = (np.cumsum(later, axis=0) > 0)[::-1]  # (N, P) whether a point is in contact at node k or later
        self.reference_data = robot.model.createData()
        used = np.asarray(plan.in_contact, dtype=bool).any(axis=0)
        self.supports = support_joints(robot.model, [f for f, ever in zip(self.frames, used) if ever])
        self.drive = TrackingController.scaled(plan, robot, damping_ratio=damping_ratio) if drive_pd else None
        angles = 2 * np.pi * np.arange(CONE_SIDES) / CONE_SIDES
        # rows of f_z >= 0 and the polygon inscribed in the cone |f_t| <= mu f_z: mu cos(pi / n) f_z - n_i . f_t >= 0
        self.cone = np.vstack([[0.0, 0.0, 1.0], np.c_[-np.cos(angles), -np.sin(angles), np.full(CONE_SIDES, np.cos(np.pi / CONE_SIDES))]])
        self._plan_momentum(plan)

    def _plan_momentum(self, plan: Result) -> None:
        """Per node k, as the verifier reads the plan (Euler): the centroidal momentum and the CoM at its hold's
        start (configuration q_{k-1} + h_{k-1}/2 v_k, velocity v_k), and the wrench about the CoM its forces and
        gravity exert over the hold."""
        model, data, h = self.model, self.model.createData(), self.reference.grid.steps_before
        q, v = np.asarray(plan.q, dtype=float), np.asarray(plan.v, dtype=float)
        n = len(q)
        self.plan_momentum, self.plan_com, self.plan_wrench = np.zeros((n, 6)), np.zeros((n, 3)), np.zeros((n, 6))
        for k in range(n):
            start = pin.integrate(model, q[k - 1], 0.5 * h[k] * v[k]) if k else pin.integrate(model, q[0], -0.5 * h[k] * v[0])
            self.plan_momentum[k] = pin.computeCentroidalMomentum(model, data, start, v[k]).vector
            self.plan_com[k] = data.com[0]
            centre = pin.centerOfMass(model, data, q[k])
            forces = np.asarray(plan.forces[k], dtype=float)
            self.plan_wrench[k] = np.r_[forces.sum(axis=0) + self.mass * model.gravity.linear,
                                        np.cross(np.asarray(plan.positions[k]) - centre, forces).sum(axis=0)]
        pin.ccrba(model, data, q[0], np.zeros(model.nv))
        self.rotational = float(np.trace(data.Ig.inertia)) / 3  # kg m^2, the angular rows' scale

    def _momentum_target(self, t: float, com: np.ndarray, momentum: np.ndarray) -> np.ndarray:
        """dh_G* (6,): the plan's contact and gravity wrench plus PD on the CoM and the centroidal momentum."""
        k = self.reference.node(t)
        if self.reference.past_end(t):
            planned, centre, wrench = np.zeros(6), self.plan_com[-1], self.plan_wrench[-1]
        else:
            e, wrench = self.reference.elapsed(t, k), self.plan_wrench[k]
            planned = self.plan_momentum[k] + e * wrench
            centre = self.plan_com[k] + e * self.plan_momentum[k][:3] / self.mass + 0.5 * e**2 * wrench[:3] / self.mass
        target = wrench + self.kd * (planned - momentum)
        target[:3] += self.kp * self.mass * (centre - com)
        return target

    def stated_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) per joint of the joints' acceleration PD (1/s^2, 1/s), as the report states them."""
        return np.full_like(self.effort, self.kp), np.full_like(self.effort, self.kd)

    def gains_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The drives' PD gains (kp, kd), each (nv - 6,): the tracking controller's, or zero without ``drive_pd``."""
        if self.drive is None:
            return np.zeros_like(self.effort), np.zeros_like(self.effort)
        return self.drive.gains_at(t)

    def _before_take_off(self, t: float) -> bool:
        """Whether a point the plan holds over t's hold leaves the ground at the next node."""
        k = self.reference.node(t)
        schedule = self.reference.in_contact
        return k + 1 < len(schedule) and bool(np.any(schedule[k] & ~schedule[k + 1]))

    def _base_target(self, t: float, q: np.ndarray, v: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """a_b* (6,): the plan's base acceleration plus the SE(3) PD, all in the base frame."""
        placement, velocity = self.reference.base(t)
        relative = pin.XYZQUATToSE3(q[:7]).actInv(placement)
        planned_v = relative.act(pin.Motion(velocity)).vector
        planned_a = relative.act(pin.Motion(acceleration[:6])).vector
        return planned_a + self.kp * pin.log6(relative).vector + self.kd * (planned_v - v[:6])

    def _swing_targets(self, t: float, points: list[int]) -> np.ndarray:
        """The world-frame accelerations (3 len(points),) of the unheld points the plan lands later: the plan's
        own plus PD to its positions and velocities (the data's current kinematics)."""
        model, data, ref = self.model, self.reference_data, self.reference
        placement, velocity = ref.base(t)
        positions, rates, _ = ref(t)
        pin.forwardKinematics(model, data, np.r_[pin.SE3ToXYZQUAT(placement), positions], np.r_[velocity, rates],
                              ref.acceleration(t))
        pin.updateFramePlacements(model, data)
        targets = []
        for p in points:
            f = self.frames[p]
            error = data.oMf[f].translation - self.data.oMf[f].translation
            rate = (pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear
                    - pin.getFrameVelocity(model, self.data, f, pin.LOCAL_WORLD_ALIGNED).linear)
            targets.append(pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear
                           + self.swing_kp * error + self.swing_kd * rate)
        return np.concatenate(targets)

    def _point_rows(self, points: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """The world-frame linear Jacobians (3 len(points), nv) of the contact points ``points`` and their
        accelerations at a = 0 (3 len(points),), from the data's current kinematics."""
        model, data = self.model, self.data
        jacobian = np.array([pin.getFrameJacobian(model, data, self.frames[p], pin.LOCAL_WORLD_ALIGNED)[:3] for p in points])
        drift = np.array([pin.getFrameClassicalAcceleration(model, data, self.frames[p], pin.LOCAL_WORLD_ALIGNED).linear
                          for p in points])
        return jacobian.reshape(-1, model.nv), drift.reshape(-1)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, plan: Result) -> np.ndarray:
        model, data, w = self.model, self.data, self.weights
        nv = model.nv
        pin.computeAllTerms(model, data, q, v)
        inertia, bias = np.triu(data.M) + np.triu(data.M, 1).T, data.nle.copy()
        pin.forwardKinematics(model, data, q, v, np.zeros(nv))
        pin.updateFramePlacements(model, data)
        planned_schedule, forces = self.reference.contacts(t)
        schedule = self._touched_down(t, planned_schedule)
        held = [int(p) for p in np.flatnonzero(schedule)]
        planned_f = forces[held]
        jacobian, drift = self._point_rows(held)
        nf = jacobian.shape[0]
        positions, rates, _ = self.reference(t)
        acceleration = self.reference.acceleration(t)
        joint_target = acceleration[6:] + self.kp * (positions - q[7:]) + self.kd * (rates - v[6:])

        # equalities on x = (a, f): the base's rows of the dynamics, the contact points stopping
        equality = np.block([[inertia[:6], -jacobian[:, :6].T], [jacobian, np.zeros((nf, nf))]])
        value = np.r_[-bias[:6], -drift - self.kd * (jacobian @ v)]
        # costs, as weighted rows
        scale = 1.0 / self.mass
        rows, targets = [], []
        share = TAKE_OFF_SHARE if self._before_take_off(t) else 1.0
        if held:
            momentum = pin.computeCentroidalMomentum(model, data, q, v).vector
            com = data.com[0]
            points = np.array([data.oMf[self.frames[p]].translation for p in held])
            wrench = np.zeros((6, nv + nf))
            for i, point in enumerate(points):
                wrench[:3, nv + 3 * i:nv + 3 * i + 3] = np.eye(3)
                wrench[3:, nv + 3 * i:nv + 3 * i + 3] = pin.skew(point - com)
            rate = np.r_[np.full(3, 1.0 / self.mass), np.full(3, 1.0 / self.rotational)] * np.sqrt(w["momentum"])
            rows.append(rate[:, None] * wrench)
            dh = self._momentum_target(t, com, momentum)
            dh[:3] -= self.mass * model.gravity.linear
            targets.append(rate * dh)
            base = np.sqrt(w["base"] * share)
            rows.append(base * np.eye(6, nv + nf))
            targets.append(base * self._base_target(t, q, v, acceleration))
            rows.append(np.sqrt(w["forces"]) * scale * np.eye(nf, nv + nf, nv))
            targets.append(np.sqrt(w["forces"]) * scale * planned_f.reshape(-1))
        else:  # in flight the joints can still turn the base (its momentum fixed): toward the plan's orientation
            turn = np.sqrt(w["flight_turn"])
            rows.append(turn * np.eye(6, nv + nf)[3:])
            targets.append(turn * self._base_target(t, q, v, acceleration)[3:])
        swing = [p for p in np.flatnonzero(~schedule & self.lands[self.reference.node(t)])]
        if swing:
            jacobian_s, drift_s = self._point_rows(swing)
            rows.append(np.sqrt(w["swing"]) * np.hstack([jacobian_s, np.zeros((3 * len(swing), nf))]))
            press = np.zeros((len(swing), 3))
            press[planned_schedule[swing], 2] = -TOUCH_DOWN_PRESS_M * self.swing_kp
            targets.append(np.sqrt(w["swing"]) * (self._swing_targets(t, swing) + press.reshape(-1) - drift_s))
        joints = w["joints"] * np.where(self.supports, share, TAKE_OFF_SHARE_OTHERS if share < 1 else 1.0)
        rows.append(np.sqrt(joints)[:, None] * np.eye(nv - 6, nv + nf, 6))
        targets.append(np.sqrt(joints) * joint_target)
        rows.append(np.sqrt(w["regularisation"]) * np.diag(np.r_[np.ones(nv), np.full(nf, scale)]))
        targets.append(np.zeros(nv + nf))
        # inequalities: friction polygons, the torque limits (tau = torque x + bias_j: the support joints' in stance,
        # every joint's over the last hold before a take-off and in flight), the speed limits
        sides = len(self.cone)
        friction = np.zeros((sides * len(held), nv + nf))
        if held:
            mu = self.terrain.friction_at(np.array([data.oMf[self.frames[p]].translation[:2] for p in held]))[0]
            for i, p in enumerate(held):
                friction[sides * i:sides * (i + 1), nv + 3 * i:nv + 3 * i + 3] = self.cone * np.array([1.0, 1.0, mu[i]])
        torque = np.hstack([inertia[6:], -jacobian[:, 6:].T])
        limits = self.supports if held and share == 1 else np.ones_like(self.supports)
        limited, effort, bias_j = torque[limits], self.effort[limits], bias[6:][limits]
        inequality = np.vstack([friction, limited, -limited])
        least = np.zeros(len(friction))
        share_of_weight = self.least_force[held] * self.mass * np.linalg.norm(model.gravity.linear) / max(len(held), 1)
        least[::sides] = np.minimum(share_of_weight, np.maximum(planned_f[:, 2], 0.0))
        bound = np.r_[least, -effort - bias_j, -effort + bias_j]
        speed, speed_bound = self._speed_rows(v, nv + nf)
        # tried in turn until one holds: in stance every joint's torque limit with the speed limits (a clipped
        # stance arm is dragged past its speed limit by the torso: the walk's wrist at 5.9 times it); the support
        # joints' with the speeds; without the speeds; the friction cones alone (MuJoCo then clips the torque); none
        # (the Solo-12 back-flip fallen on its back, 2.2 s)
        sets = [(np.vstack([inequality, speed]), np.r_[bound, speed_bound]), (inequality, bound), (friction, least),
                (friction[:0], least[:0])]
        if not limits.all():
            sets.insert(0, (np.vstack([friction, torque, -torque, speed]),
                            np.r_[least, -self.effort - bias[6:], -self.effort + bias[6:], speed_bound]))
        cost, target = np.vstack(rows), np.concatenate(targets)
        for inequality, bound in sets:
            x = least_squares(cost, target, equality, value, inequality, bound)
            if x is not None:
                break
        return torque @ x + bias[6:]

    def _touched_down(self, t: float, schedule: np.ndarray) -> np.ndarray:
        """The plan's held points ``schedule`` (P,) less those it lands over t's hold that are still more than
        :data:`TOUCH_DOWN_HEIGHT_M` above the ground (the data's current kinematics): held in the air, their planned
        forces would accelerate the legs that nothing pushes back (the walk's ankles at 3 times their limit); until
        they touch, they are the landing points the swing task tracks."""
        k = self.reference.node(t)
        landing = np.flatnonzero(schedule & ~self.reference.in_contact[k - 1]) if k else []
        if not len(landing):
            return schedule
        points = np.array([self.data.oMf[self.frames[p]].translation for p in landing])
        above = points[:, 2] - self.terrain.height(points[:, :2])[0] > TOUCH_DOWN_HEIGHT_M
        schedule = schedule.copy()
        schedule[landing[above]] = False
        return schedule

    def _speed_rows(self, v: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows on x = (a, f) (2 J, width) and bounds of -s vmax_j <= v_j + a_j T <= s vmax_j for the J joints with
        a finite positive velocity limit (T :data:`SPEED_HORIZON_S`, s :data:`SPEED_SHARE`)."""
        limited = self.speed_limit > 0
        rows = np.eye(self.model.nv - 6, width, 6)[limited]
        limit, speed = SPEED_SHARE * self.speed_limit[limited], v[6:][limited]
        return np.vstack([rows, -rows]), np.r_[-limit - speed, speed - limit] / SPEED_HORIZON_S


def default_frequency(plan: Result, robot: Robot) -> float:
    """Hz, the balance controller's default PD bandwidth on ``plan``: :data:`BALANCE_FREQUENCY_HZ`, times
    sqrt(:data:`PENDULUM_HEIGHT_M` / h) where the centre of mass's height h above the ground at the plan's start is
    more. A taller robot tips over more slowly (its pendulum frequency sqrt(g / h)), and its PD keeps the same share
    of it: at 5 Hz a 2 ms sensing delay let the G1 back-flip fall after its landing, at 3.5 Hz it runs."""
    model = robot.model
    com = pin.centerOfMass(model, model.createData(), np.asarray(plan.q[0], dtype=float))
    height = float(com[2] - plan_terrain(plan).height(com[None, :2])[0][0])
    return BALANCE_FREQUENCY_HZ * float(np.sqrt(PENDULUM_HEIGHT_M / max(height, PENDULUM_HEIGHT_M)))


def support_joints(model: pin.Model, frames: list[int]) -> np.ndarray:
    """(nv - 6,) bool: whether each joint lies between the base and one of the frames (one-dof joints)."""
    chain = set()
    for frame in frames:
        joint = model.frames[frame].parentJoint
        while joint > 1:
            chain.add(joint)
            joint = model.parents[joint]
    return np.array([j in chain for j in range(2, model.njoints)])
