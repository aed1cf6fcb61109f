"""Beyond the grid: each flight replayed through forward dynamics; the representation's drift."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .boundaries import pose_error
from .context import Context, points_and_com
from .tolerances import ROLLOUT_SUBSTEPS, TRACKING_RATE


def rollout(ctx: Context) -> dict[str, float]:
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

    A trapezoid plan (velocities at the nodes, every rate linear over an interval) is replayed from its
    flight's first node to its last, where the landing's forces start: each interval with the joints'
    reference at the mean of its ends' accelerations (which the trapezoid's joint positions follow
    exactly) and the torques linear between its ends.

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

    def holds(first, end):
        """A flight's holds, each (reference q and v at its start, the joints' reference acceleration, its
        duration, the torques at its start and end, the forces), and the plan's configuration at the end."""
        if ctx.trapezoid:  # interval by interval, from node first to node end - 1
            return ([(r.q[k], r.v[k], 0.5 * (r.a[k] + r.a[k + 1]), steps[k], r.tau[k], r.tau[k + 1], ctx.forces[k])
                     for k in range(first, end - 1)], r.q[end - 1])
        # node k's hold: from one interval middle to the next
        return [(*middle(k), r.a[k], ctx.node_steps[k], r.tau[k], r.tau[k], ctx.forces[k]) for k in range(first, end)], middle(end)[0]

    def acceleration(q, v, hold, elapsed):
        """Forward dynamics at ``elapsed`` s into ``hold``; also the feedback torque's peak."""
        reference_q, reference_v, reference_a, duration, tau_start, tau_end, forces = hold
        joint_error = reference_q[7:] + elapsed * reference_v[6:] + 0.5 * elapsed**2 * reference_a[6:] - q[7:]
        joint_rate_error = reference_v[6:] + elapsed * reference_a[6:] - v[6:]
        inverse_inertia = pin.computeMinverse(model, data, q)[6:, 6:]
        feedback = np.linalg.solve(inverse_inertia, stiffness * joint_error + damping * joint_rate_error)
        pin.forwardKinematics(model, data, q)
        tau = np.concatenate([zeros, tau_start + (tau_end - tau_start) * (elapsed / duration) + feedback])
        return pin.aba(model, data, q, v, tau, ctx.fext(q, forces)), float(np.abs(feedback).max(initial=0.0))

    for first, end in ctx.phases:
        if ctx.contact[first].any():
            continue
        flight, planned = holds(first, end)
        if not flight:  # a one-node flight of a trapezoid plan: nothing between its landing's forces and the push-off's
            continue
        q, v = np.array(flight[0][0]), np.array(flight[0][1])
        peak = 0.0
        with np.errstate(all="ignore"):
            for step in range(len(flight) * ROLLOUT_SUBSTEPS):
                hold, substep = flight[step // ROLLOUT_SUBSTEPS], step % ROLLOUT_SUBSTEPS
                dt = hold[3] / ROLLOUT_SUBSTEPS
                elapsed = substep * dt
                a1, f1 = acceleration(q, v, hold, elapsed)
                v2 = v + 0.5 * dt * a1
                a2, f2 = acceleration(pin.integrate(model, q, 0.5 * dt * v), v2, hold, elapsed + 0.5 * dt)
                v3 = v + 0.5 * dt * a2
                a3, f3 = acceleration(pin.integrate(model, q, 0.5 * dt * v2), v3, hold, elapsed + 0.5 * dt)
                v4 = v + dt * a3
                a4, f4 = acceleration(pin.integrate(model, q, dt * v3), v4, hold, elapsed + dt)
                q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
                v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
                peak = max(peak, f1, f2, f3, f4)
                if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                    return dict.fromkeys(out, np.inf)
        position, rotation = pose_error(np.concatenate([q[:7], planned[7:]]), planned)
        rolled_points, rolled_com = points_and_com(ctx, q)
        planned_points, planned_com = points_and_com(ctx, planned)
        out["rollout_base_position"] = max(out["rollout_base_position"], position)
        out["rollout_base_rotation"] = max(out["rollout_base_rotation"], rotation)
        out["rollout_com"] = max(out["rollout_com"], float(np.linalg.norm(rolled_com - planned_com)))
        out["rollout_feedback_torque"] = max(out["rollout_feedback_torque"], peak)
        if len(ctx.frames):
            drift = float(np.linalg.norm(rolled_points - planned_points, axis=1).max())
            out["rollout_contact_points"] = max(out["rollout_contact_points"], drift)
    return out


def representation_drift(ctx: Context) -> dict[str, float]:
    """The base poses against the exact SE(3) integration of the base twists, per phase from its first node.

    Over phase nodes first..end, M_{k+1} = M_k Exp(h V_{k+1}) (the trapezoid's mean twist) from M_first = the
    first node's pose; the largest position (m) and rotation (rad) gap to the
    trajectory's own poses. Zero for se3, quat2 and quat3, whose integration is
    that exponential; a first-order integration (quat1, rpy) leaves a gap.
    """
    poses = [pin.XYZQUATToSE3(q[:7]) for q in ctx.result.q]
    twists = ctx.interval_velocities()[:, :6]  # V_{k+1}, or the trapezoid's (V_k + V_{k+1}) / 2
    position = rotation = 0.0
    for first, end in ctx.phases:
        exact = poses[first]
        for k in range(first, end):
            exact = exact * pin.exp6(pin.Motion(ctx.steps[k] * twists[k]))
            gap = exact.inverse() * poses[k + 1]
            position = max(position, float(np.linalg.norm(poses[k + 1].translation - exact.translation)))
            rotation = max(rotation, float(np.linalg.norm(pin.log3(gap.rotation))))
    return {"drift_position_m": position, "drift_rotation_rad": rotation}
