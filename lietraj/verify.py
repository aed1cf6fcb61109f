"""Independent checks of a trajectory from its Pinocchio-format arrays alone (docs/verification.md).

:func:`verify` recomputes the physics with Pinocchio, without the NLP's
residuals, in four groups:

* **at the nodes**: unactuated base wrench, torques (against the effort
  limits and against the stored torques), friction cone (in the terrain's
  surface frame) and force bound with the problem's own mu and force limit,
  contact height, slip and ground penetration of the contact points (from
  forward kinematics of q, against the result's terrain), no joint origin below
  the ground, joint position and velocity limits, and the
  transcription's velocity and joint integration;
* **boundaries**: the start and target configurations reached, v = 0 at both
  ends;
* **beyond the grid**: centroidal consistency (the momentum from q and v
  against the impulse of gravity and the contact forces; the centre of mass
  from q alone against the motion the forces imply, ballistic in flight) and
  a rollout (each flight replayed through forward dynamics with RK4 at h/10
  from the plan's state at its start, the planned torques with the joints
  tracked and the base free; drift of base pose, centre of mass and contact
  points at the flight's end);
* **the representation's discretisation drift**, reported apart (``drift_*``)
  with its own threshold and never a failure: the gap between the base poses
  of the trajectory and the exact rigid-body integration of its base twists.

The transcription's semi-implicit Euler (v_{k+1} = v_k + h a_k, q_{k+1} =
q_k (+) h v_{k+1}) is leapfrog with v_{k+1} the velocity over [t_k, t_{k+1}]:
node k's forces and torques act over [t_k - h/2, t_k + h/2], and the velocity
at node time t_k is (v_k + v_{k+1}) / 2. The checks beyond the grid read the
trajectory that way, so that a sound solution agrees with them to O(h^2). Where
the steps differ (a phase with its own step), interval k lasts h_k = t_{k+1} - t_k,
node k's forces act from the middle of interval k - 1 to the middle of interval k,
hbar_k = (h_{k-1} + h_k) / 2, and v_{k+1} = v_k + hbar_k a_k.

:func:`task_outcome` decides whether the motion did the task (target reached;
for flips a full turn; for the handstand the base upside down).

Over 300 lines: the checks share one context (model, step, phases, limits, terrain) and one
verdict, and docs/verification.md follows this file section by section.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .problem import DYNAMICS_FORMS, FORCE_LIMIT_IN_WEIGHTS, Problem, average_weights, node_steps
from .result import Result
from .robots import Robot, robot_of
from .terrain import FRICTION_COEFFICIENT, Terrain, surface_frame

#: What each physical check's maximum is held to; a larger value fails verification.
#: Units: N or N m (forces, torques), m, rad, m/s, rad/s. Why each value: docs/verification.md.
TOLERANCES = {
    # at the nodes
    "base_wrench": 1e-2,  # N or N m left on the unactuated base
    "torque_excess": 1e-2,  # N m beyond the effort limit
    "torque_mismatch": 1e-2,  # N m between the stored torques and inverse dynamics
    "friction_excess": 1e-2,  # N outside the friction pyramid (or pulling the ground)
    "force_bound_excess": 1e-2,  # N beyond the force limit
    "contact_height": 1e-4,  # m off the ground (the terrain) for a point in contact
    "slip": 1e-4,  # m of horizontal move of a point in contact between two nodes
    "force_off_contact": 1e-2,  # N of a recorded force on a point at a node it is not in contact at
    "position_mismatch": 1e-4,  # m between a recorded contact-point position and where q puts the point
    "penetration": 1e-4,  # m of a contact point below the ground
    "body_below_ground": 1e-4,  # m of a joint origin below the ground
    "joint_position_excess": 1e-3,  # rad (or m) beyond a joint position limit
    "joint_velocity_excess": 1e-3,  # rad/s (or m/s) beyond a joint velocity limit
    "velocity_integration": 1e-4,  # m/s or rad/s: v_{k+1} - v_k - h a_k
    "joint_integration": 1e-4,  # rad: s_{k+1} - s_k - h v_{k+1} for the joints
    # boundaries
    "start_position": 1e-3,  # m between the first base position and the start
    "start_rotation": 1e-2,  # rad: base orientation and joints at the first node against the start
    "target_position": 1e-2,  # m between the last base position and the target
    "target_rotation": 5e-2,  # rad: base orientation and joints at the last node against the target
    "end_velocity": 1e-3,  # m/s or rad/s of any velocity at the first and last node
    # beyond the grid: centroidal consistency
    "linear_momentum": 0.2,  # m/s: CoM velocity gained beyond the impulse of gravity and the forces, per phase
    "angular_momentum": 0.2,  # rad/s: angular momentum about the CoM beyond the forces' moment, over I_G, per phase
    "com_acceleration": 2.0,  # m/s^2 (0.2 g): CoM acceleration from q alone against gravity and the forces, per node
    "ballistic_flight": 1e-2,  # m: CoM from q alone against the best free-fall parabola of each flight phase
    # beyond the grid: each flight phase rolled out at h/10 from its start, joints tracked, base free
    "rollout_base_position": 2e-2,  # m
    "rollout_base_rotation": 5e-2,  # rad
    "rollout_com": 2e-2,  # m
    "rollout_contact_points": 5e-2,  # m, the largest over the contact points
}

#: The representation's discretisation drift (m, rad over a phase): reported, compared with
#: these (``drift_within_threshold``), never a verification failure.
DRIFT_THRESHOLD = {"drift_position_m": 1e-2, "drift_rotation_rad": 2e-2}

#: Target reached (task success) when the final base pose is within these of the target (m, rad).
TARGET_TOLERANCE = {"position_m": TOLERANCES["target_position"], "rotation_rad": TOLERANCES["target_rotation"]}

#: RK4 steps per node interval in the rollout (h / ROLLOUT_SUBSTEPS each); even, so that the
#: switches of the centred hold at t_k + h/2 fall on a step.
ROLLOUT_SUBSTEPS = 10

#: The rollout's joint tracking: the joints' error to the plan decays critically damped at this rate
#: (rad/s; a 10 Hz position loop). Stable under RK4 at h / ROLLOUT_SUBSTEPS for h up to 0.1 s.
TRACKING_RATE = 2 * np.pi * 10.0


class _Context:
    """What every check needs: the model, the step, the contact frames, the limits, the phases."""

    def __init__(self, result: Result, robot: Robot):
        self.result, self.robot = result, robot
        self.model = model = robot.model
        self.data = model.createData()
        self.times = times = np.asarray(result.times, dtype=float)
        self.n = len(times)
        if self.n < 2:
            raise ValueError("a trajectory to verify needs at least two nodes")
        self.steps = np.diff(times)  # each interval's step: a phase may have its own
        if not np.all(self.steps > 0):
            raise ValueError(f"node times must increase; the smallest step is {self.steps.min():.6g} s")
        self.node_steps = node_steps(self.steps)
        self.next_weight = average_weights(self.steps)
        if result.q.shape[1] != model.nq or result.v.shape[1] != model.nv:
            raise ValueError(f"trajectory has nq={result.q.shape[1]}, nv={result.v.shape[1]}; robot {robot.name!r} has nq={model.nq}, nv={model.nv}")
        for name in ("q", "v", "a", "tau", "forces"):
            if not np.all(np.isfinite(getattr(result, name))):
                raise ValueError(f"the trajectory's {name} has non-finite entries")
        self.frames = [robot.frame_id(name) for name in result.contact_names]
        self.mass = robot.mass
        self.gravity = np.array(model.gravity.linear)
        weight = self.mass * float(np.linalg.norm(self.gravity))
        mu = getattr(result, "friction_coefficient", None)
        limit = getattr(result, "force_limit", None)
        self.mu = FRICTION_COEFFICIENT if mu is None else float(mu)
        self.force_limit = FORCE_LIMIT_IN_WEIGHTS * weight if limit is None else float(limit)
        dynamics = getattr(result, "dynamics", None) or "node"
        if dynamics not in DYNAMICS_FORMS:
            raise ValueError(f"dynamics must be one of {', '.join(DYNAMICS_FORMS)}, got {dynamics!r}")
        self.dynamics = dynamics
        self.terrain = Terrain.from_dict({**(getattr(result, "terrain", None) or {}), "friction": self.mu})
        self.contact = np.asarray(result.in_contact, dtype=bool)
        self.forces = np.where(self.contact[..., None], result.forces, 0.0)
        changes = [k for k in range(1, self.n) if not np.array_equal(self.contact[k], self.contact[k - 1])]
        starts = [0] + changes
        self.phases = list(zip(starts, starts[1:] + [self.n - 1]))  # (first node, the next phase's first node)
        self.positions = np.zeros((self.n, len(self.frames), 3))  # contact points by forward kinematics of q
        self.com = np.zeros((self.n, 3))
        for k, q in enumerate(result.q):
            self.positions[k], self.com[k] = _points_and_com(self, q)

    def fext(self, q: np.ndarray, forces: np.ndarray) -> pin.StdVec_Force:
        """World-frame forces at the contact points as Pinocchio's joint-local external forces (needs oMi of q)."""
        model, data = self.model, self.data
        out = pin.StdVec_Force()
        out.extend([pin.Force.Zero() for _ in range(model.njoints)])
        for frame_id, force in zip(self.frames, forces):
            if not force.any():
                continue
            frame = model.frames[frame_id]
            joint = frame.parentJoint
            local = data.oMi[joint].rotation.T @ force
            out[joint] = out[joint] + pin.Force(local, np.cross(frame.placement.translation, local))
        return out


def verify(result: Result, robot: Robot | None = None) -> dict[str, float | bool | list]:
    """Maxima of the physical violations of ``result``, the representation's drift, and the verdict.

    Keys: every key of :data:`TOLERANCES` (a float, the worst case; NaN where the
    check cannot be made, e.g. no target stored), ``drift_position_m`` and
    ``drift_rotation_rad`` with ``drift_within_threshold`` (:data:`DRIFT_THRESHOLD`),
    ``rollout_feedback_torque`` (N m, the largest joint torque the flight replay's tracking added to
    the planned torques; a figure, not a check), ``failed`` (the keys beyond their tolerance, worst
    ratio first), ``not_checked`` and ``passed`` (no key failed). ``robot`` defaults to the result's own (:func:`lietraj.robots.robot_of`).
    """
    ctx = _Context(result, robot or robot_of(result))
    report: dict = {}
    report |= _node_checks(ctx)
    report |= _boundary_checks(ctx)
    report |= _centroidal_checks(ctx)
    report |= _rollout(ctx)
    feedback = float(report["rollout_feedback_torque"])
    report = {key: float(report[key]) for key in TOLERANCES}
    drift = representation_drift(ctx)
    failed = [key for key in TOLERANCES if not report[key] <= TOLERANCES[key] and not np.isnan(report[key])]
    failed.sort(key=lambda key: -report[key] / TOLERANCES[key])
    report |= drift
    report["rollout_feedback_torque"] = feedback
    report["drift_within_threshold"] = all(drift[key] <= limit for key, limit in DRIFT_THRESHOLD.items())
    report["failed"] = failed
    report["not_checked"] = [key for key in TOLERANCES if np.isnan(report[key])]
    report["passed"] = not failed
    return report


def _node_checks(ctx: _Context) -> dict[str, float]:
    model, data, r = ctx.model, ctx.data, ctx.result
    effort = model.effortLimit[6:]
    out = dict.fromkeys(("base_wrench", "torque_excess", "torque_mismatch", "friction_excess", "force_bound_excess",
                         "contact_height", "body_below_ground"), 0.0)
    gap = ctx.positions[..., 2] - ctx.terrain.height(ctx.positions[..., :2])[0].reshape(ctx.positions.shape[:2])
    for k in range(ctx.n):
        q, v, a = r.q[k], r.v[k], r.a[k]
        generalized = pin.rnea(model, data, q, v, a)
        if ctx.dynamics == "average" and k < ctx.n - 1:
            later = ctx.next_weight[k]
            generalized = (1.0 - later) * generalized + later * pin.rnea(model, data, q, r.v[k + 1], a)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for j, frame in enumerate(ctx.frames):
            if not ctx.contact[k, j]:
                continue
            force = ctx.forces[k, j]
            jacobian = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            generalized = generalized - jacobian.T @ force
            out["friction_excess"] = max(out["friction_excess"], float((_outward_faces(ctx.terrain, ctx.positions[k, j]) @ force).max()))
            out["force_bound_excess"] = max(out["force_bound_excess"], float(np.linalg.norm(force)) - ctx.force_limit)
            out["contact_height"] = max(out["contact_height"], abs(gap[k, j]))
        origins = np.array([data.oMi[joint].translation for joint in range(1, model.njoints)])
        lowest_joint = float(np.min(origins[:, 2] - ctx.terrain.height(origins[:, :2])[0]))
        out["body_below_ground"] = max(out["body_below_ground"], -lowest_joint)
        out["base_wrench"] = max(out["base_wrench"], float(np.abs(generalized[:6]).max()))
        out["torque_excess"] = max(out["torque_excess"], float((np.abs(generalized[6:]) - effort).max()))
        out["torque_mismatch"] = max(out["torque_mismatch"], float(np.abs(generalized[6:] - r.tau[k]).max()))
    joints = r.q[:, 7:]
    out["joint_position_excess"] = max(0.0, float(np.max(joints - model.upperPositionLimit[7:])),
                                       float(np.max(model.lowerPositionLimit[7:] - joints)))
    out["joint_velocity_excess"] = max(0.0, float(np.max(np.abs(r.v[:, 6:]) - model.velocityLimit[6:])))
    out["penetration"] = max(0.0, float(-gap.min()))
    out["slip"] = _max_slip(ctx.positions, ctx.contact)
    off = np.linalg.norm(np.asarray(r.forces, dtype=float), axis=-1)[~ctx.contact]
    out["force_off_contact"] = float(off.max(initial=0.0))
    recorded = np.asarray(r.positions, dtype=float)
    # a trajectory from elsewhere records no positions (lietraj reads them as zeros): nothing to compare
    out["position_mismatch"] = float(np.linalg.norm(recorded - ctx.positions, axis=-1).max()) if recorded.any() else float("nan")
    out["velocity_integration"] = float(np.abs(r.v[1:] - r.v[:-1] - ctx.node_steps[:-1, None] * r.a[:-1]).max())
    out["joint_integration"] = float(np.abs(joints[1:] - joints[:-1] - ctx.steps[:, None] * r.v[1:, 6:]).max())
    return out


def _outward_faces(terrain: Terrain, point: np.ndarray) -> np.ndarray:
    """(5, 3): rows whose product with a contact force at ``point`` is its excess outside the friction
    pyramid of the surface there, -(mu n +- t_i) . f, and its pull on the ground, -n . f."""
    frame = surface_frame(terrain.height(point[:2])[1])[0][0]
    mu = terrain.friction_at(point[:2])[0][0]
    return -np.stack([mu * frame[0] + frame[1], mu * frame[0] - frame[1], mu * frame[0] + frame[2], mu * frame[0] - frame[2], frame[0]])


def _max_slip(positions: np.ndarray, in_contact: np.ndarray) -> float:
    """Largest horizontal move of a contact point between two nodes it is in contact at."""
    both = in_contact[1:] & in_contact[:-1]
    if not both.any():
        return 0.0
    step = np.abs(positions[1:, :, :2] - positions[:-1, :, :2])
    return float(step[both].max())


def _pose_error(q: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """(base position error m, largest of base rotation error and joint errors rad) of q against reference."""
    pose, ref = pin.XYZQUATToSE3(q[:7]), pin.XYZQUATToSE3(reference[:7])
    rotation = float(np.linalg.norm(pin.log3(ref.rotation.T @ pose.rotation)))
    joints = float(np.abs(q[7:] - reference[7:]).max()) if len(q) > 7 else 0.0
    return float(np.linalg.norm(pose.translation - ref.translation)), max(rotation, joints)


def _boundary_checks(ctx: _Context) -> dict[str, float]:
    r = ctx.result
    out = {"end_velocity": float(max(np.abs(r.v[0]).max(), np.abs(r.v[-1]).max()))}
    for end, node in (("start", 0), ("target", -1)):
        reference = getattr(r, f"{end}_q", None)
        if reference is None or np.size(reference) != ctx.model.nq:
            out[f"{end}_position"] = out[f"{end}_rotation"] = np.nan
        else:
            out[f"{end}_position"], out[f"{end}_rotation"] = _pose_error(r.q[node], np.asarray(reference, dtype=float))
    return out


def _centroidal_checks(ctx: _Context) -> dict[str, float]:
    """Centroidal consistency (the half-step reading of v: see the module docstring)."""
    model, data, r, m, n = ctx.model, ctx.data, ctx.result, ctx.mass, ctx.n
    # the momentum over each interval: A_G at the interval's middle configuration times its velocity v_{k+1};
    # the end nodes' own momentum (zero where v = 0) stands for the intervals outside the motion
    momentum = np.zeros((n + 1, 6))
    momentum[0] = pin.computeCentroidalMomentum(model, data, r.q[0], r.v[0]).vector
    momentum[-1] = pin.computeCentroidalMomentum(model, data, r.q[-1], r.v[-1]).vector
    for k in range(n - 1):
        middle = pin.integrate(model, r.q[k], 0.5 * ctx.steps[k] * r.v[k + 1])
        momentum[k + 1] = pin.computeCentroidalMomentum(model, data, middle, r.v[k + 1]).vector
    # the wrench of gravity and the contact forces at node k, about its CoM, and node k's impulse misfit
    wrench = np.zeros((n, 6))
    wrench[:, :3] = m * ctx.gravity + ctx.forces.sum(axis=1)
    wrench[:, 3:] = np.cross(ctx.positions - ctx.com[:, None, :], ctx.forces).sum(axis=1)
    residual = momentum[1:] - momentum[:-1] - ctx.node_steps[:, None] * wrench
    inertia = np.zeros((n, 3, 3))
    for k in range(n):
        pin.ccrba(model, data, r.q[k], r.v[k])
        inertia[k] = data.Ig.inertia
    linear = angular = flight = 0.0
    for first, following in ctx.phases:
        nodes = np.arange(first, following if following < n - 1 else n)
        total = np.cumsum(residual[nodes], axis=0)
        linear = max(linear, float(np.linalg.norm(total[:, :3], axis=1).max()) / m)
        spin = np.linalg.solve(inertia[nodes], total[:, 3:, None])[..., 0]
        angular = max(angular, float(np.linalg.norm(spin, axis=1).max()))
        if not ctx.contact[first].any() and following - first >= 2:
            flight = max(flight, _ballistic_misfit(ctx.com[first : following + 1], ctx.times[first : following + 1], ctx.gravity))
    # the CoM from q alone: second differences (over unequal steps where they are) against gravity and the forces
    slopes = np.diff(ctx.com, axis=0) / ctx.steps[:, None]
    second = np.diff(slopes, axis=0) / ctx.node_steps[1:-1, None]
    acceleration = np.linalg.norm(second - wrench[1:-1, :3] / m, axis=1)
    return {"linear_momentum": linear, "angular_momentum": angular,
            "com_acceleration": float(acceleration.max()) if acceleration.size else 0.0, "ballistic_flight": flight}


def _ballistic_misfit(com: np.ndarray, times: np.ndarray, gravity: np.ndarray) -> float:
    """Largest distance (m) of the CoM positions of a flight (at ``times``) to the best parabola c0 + c1 t + g t^2 / 2."""
    t = times - times[0]
    free = com - 0.5 * np.outer(t**2, gravity)
    basis = np.stack([np.ones_like(t), t], axis=1)
    coefficients = np.linalg.lstsq(basis, free, rcond=None)[0]
    return float(np.linalg.norm(free - basis @ coefficients, axis=1).max())


def _rollout(ctx: _Context) -> dict[str, float]:
    """Each flight phase replayed through forward dynamics, RK4 at h / ROLLOUT_SUBSTEPS, with the joints
    tracked and the base free; the base pose, CoM and contact points at the phase's end against the plan's.

    The replay runs over the flight as the centred hold reads it: from the middle of the interval before
    the phase's first node (q_{first-1} (+) h/2 v_first, velocity v_first) to the middle of the interval
    before the landing node (q_{end-1} (+) h/2 v_end), where the landing's forces start. Joint torques:
    the planned ones, node k's over t_k +- h/2, plus a feedback that makes the joints' error to the
    plan's own joint motion (the centred hold's: acceleration a_k over t_k +- h/2, through the interval
    middles) decay critically damped at TRACKING_RATE (through the joints' inertia as the floating base
    sees it, ((M^-1)_jj)^-1). Joint torques move no centre of mass and change no momentum, so the base
    and CoM still follow from the plan's physics alone, and a plan whose base motion does not follow
    from its joint motion and forces ends off; the feedback only removes the drift of light links
    (docs/verification.md, "Beyond the grid: rollout").

    Contact phases are not rolled out: replaying prescribed forces on a foot in contact is unstable
    with a time constant shorter than a node step (docs/verification.md)."""
    model, data, r, steps = ctx.model, ctx.data, ctx.result, ctx.steps
    out = dict.fromkeys(("rollout_base_position", "rollout_base_rotation", "rollout_com", "rollout_contact_points"), 0.0)
    out["rollout_feedback_torque"] = 0.0
    zeros = np.zeros(6)
    stiffness, damping = TRACKING_RATE**2, 2.0 * TRACKING_RATE

    def middle(k):
        """The plan's state at the middle of the interval before node k (before the first node: v_0 back)."""
        if k == 0:
            return pin.integrate(model, r.q[0], -0.5 * steps[0] * r.v[0]), r.v[0]
        return pin.integrate(model, r.q[k - 1], 0.5 * steps[k - 1] * r.v[k]), r.v[k]

    def acceleration(q, v, node, elapsed):
        """Forward dynamics at ``elapsed`` s into node ``node``'s hold; also the feedback torque's peak."""
        reference_q, reference_v = references[node]
        joint_error = reference_q[7:] + elapsed * reference_v[6:] + 0.5 * elapsed**2 * r.a[node, 6:] - q[7:]
        joint_rate_error = reference_v[6:] + elapsed * r.a[node, 6:] - v[6:]
        inverse_inertia = pin.computeMinverse(model, data, q)[6:, 6:]
        feedback = np.linalg.solve(inverse_inertia, stiffness * joint_error + damping * joint_rate_error)
        pin.forwardKinematics(model, data, q)
        tau = np.concatenate([zeros, r.tau[node] + feedback])
        return pin.aba(model, data, q, v, tau, ctx.fext(q, ctx.forces[node])), float(np.abs(feedback).max(initial=0.0))

    for first, end in ctx.phases:
        if ctx.contact[first].any():
            continue
        references = {k: middle(k) for k in range(first, end)}
        q, v = (np.array(x) for x in references[first])
        peak = 0.0
        with np.errstate(all="ignore"):
            for step in range((end - first) * ROLLOUT_SUBSTEPS):
                node, substep = first + step // ROLLOUT_SUBSTEPS, step % ROLLOUT_SUBSTEPS
                dt = ctx.node_steps[node] / ROLLOUT_SUBSTEPS  # node k's hold: from one interval middle to the next
                elapsed = substep * dt
                a1, f1 = acceleration(q, v, node, elapsed)
                v2 = v + 0.5 * dt * a1
                a2, f2 = acceleration(pin.integrate(model, q, 0.5 * dt * v), v2, node, elapsed + 0.5 * dt)
                v3 = v + 0.5 * dt * a2
                a3, f3 = acceleration(pin.integrate(model, q, 0.5 * dt * v2), v3, node, elapsed + 0.5 * dt)
                v4 = v + dt * a3
                a4, f4 = acceleration(pin.integrate(model, q, dt * v3), v4, node, elapsed + dt)
                q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
                v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
                peak = max(peak, f1, f2, f3, f4)
                if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                    return dict.fromkeys(out, np.inf)
        planned = middle(end)[0]
        position, rotation = _pose_error(np.concatenate([q[:7], planned[7:]]), planned)
        rolled_points, rolled_com = _points_and_com(ctx, q)
        planned_points, planned_com = _points_and_com(ctx, planned)
        out["rollout_base_position"] = max(out["rollout_base_position"], position)
        out["rollout_base_rotation"] = max(out["rollout_base_rotation"], rotation)
        out["rollout_com"] = max(out["rollout_com"], float(np.linalg.norm(rolled_com - planned_com)))
        out["rollout_feedback_torque"] = max(out["rollout_feedback_torque"], peak)
        if len(ctx.frames):
            drift = float(np.linalg.norm(rolled_points - planned_points, axis=1).max())
            out["rollout_contact_points"] = max(out["rollout_contact_points"], drift)
    return out


def _points_and_com(ctx: _Context, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the contact points (P, 3) and the CoM at q."""
    pin.framesForwardKinematics(ctx.model, ctx.data, q)
    points = np.array([ctx.data.oMf[f].translation for f in ctx.frames]).reshape(-1, 3)
    return points, pin.centerOfMass(ctx.model, ctx.data, q)


def representation_drift(ctx: _Context) -> dict[str, float]:
    """The base poses against the exact SE(3) integration of the base twists, per phase from its first node.

    Over phase nodes first..end, M_{k+1} = M_k Exp(h V_{k+1}) from M_first = the
    first node's pose; the largest position (m) and rotation (rad) gap to the
    trajectory's own poses. Zero for se3, quat2 and quat3, whose integration is
    that exponential; a first-order integration (quat1, rpy) leaves a gap.
    """
    r = ctx.result
    poses = [pin.XYZQUATToSE3(q[:7]) for q in r.q]
    position = rotation = 0.0
    for first, end in ctx.phases:
        exact = poses[first]
        for k in range(first, end):
            exact = exact * pin.exp6(pin.Motion(ctx.steps[k] * r.v[k + 1][:6]))
            gap = exact.inverse() * poses[k + 1]
            position = max(position, float(np.linalg.norm(poses[k + 1].translation - exact.translation)))
            rotation = max(rotation, float(np.linalg.norm(pin.log3(gap.rotation))))
    return {"drift_position_m": position, "drift_rotation_rad": rotation}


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
