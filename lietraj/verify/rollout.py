"""Beyond the grid: each flight replayed through forward dynamics; the representation's drift."""

from __future__ import annotations

from typing import NamedTuple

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
    out = dict.fromkeys(("rollout_base_position", "rollout_base_rotation", "rollout_com", "rollout_contact_points",
                         "rollout_feedback_torque"), 0.0)
    for first, end in ctx.phases:
        if ctx.contact[first].any():
            continue
        flight, planned = flight_holds(ctx, first, end)
        if not flight:  # a one-node flight of a trapezoid plan: nothing between its landing's forces and the push-off's
            continue
        replayed = replay(ctx, flight)
        if replayed is None:
            return dict.fromkeys(out, np.inf)
        q, peak = replayed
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


class Hold(NamedTuple):
    """A stretch of a flight's replay: the joints' reference (q and v at its start, a constant acceleration),
    its duration (s), the planned torques at its start and end (linear between), the planned forces."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    duration: float
    tau_start: np.ndarray
    tau_end: np.ndarray
    forces: np.ndarray


def interval_middle(ctx: Context, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The plan's state at the middle of the interval before node k (before the first node: v_0 back)."""
    r, steps = ctx.result, ctx.steps
    if k == 0:
        return pin.integrate(ctx.model, r.q[0], -0.5 * steps[0] * r.v[0]), r.v[0]
    return pin.integrate(ctx.model, r.q[k - 1], 0.5 * steps[k - 1] * r.v[k]), r.v[k]


def flight_holds(ctx: Context, first: int, end: int) -> tuple[list[Hold], np.ndarray]:
    """The holds of the flight over nodes first..end, and the plan's configuration where its replay ends."""
    r, steps = ctx.result, ctx.steps
    if ctx.trapezoid:  # interval by interval, from node first to node end - 1
        return ([Hold(r.q[k], r.v[k], 0.5 * (r.a[k] + r.a[k + 1]), steps[k], r.tau[k], r.tau[k + 1], ctx.forces[k])
                 for k in range(first, end - 1)], r.q[end - 1])
    # node k's hold: from one interval middle to the next
    return ([Hold(*interval_middle(ctx, k), r.a[k], ctx.node_steps[k], r.tau[k], r.tau[k], ctx.forces[k]) for k in range(first, end)],
            interval_middle(ctx, end)[0])


def acceleration(ctx: Context, q: np.ndarray, v: np.ndarray, hold: Hold, elapsed: float) -> tuple[np.ndarray, float]:
    """Forward dynamics at ``elapsed`` s into ``hold``, the joints tracking its reference critically damped at
    TRACKING_RATE through ((M^-1)_jj)^-1; also the feedback torque's peak (N m)."""
    model, data = ctx.model, ctx.data
    joint_error = hold.q[7:] + elapsed * hold.v[6:] + 0.5 * elapsed**2 * hold.a[6:] - q[7:]
    joint_rate_error = hold.v[6:] + elapsed * hold.a[6:] - v[6:]
    inverse_inertia = pin.computeMinverse(model, data, q)[6:, 6:]
    feedback = np.linalg.solve(inverse_inertia, TRACKING_RATE**2 * joint_error + 2.0 * TRACKING_RATE * joint_rate_error)
    pin.forwardKinematics(model, data, q)
    tau = np.concatenate([np.zeros(6), hold.tau_start + (hold.tau_end - hold.tau_start) * (elapsed / hold.duration) + feedback])
    return pin.aba(model, data, q, v, tau, ctx.fext(q, hold.forces)), float(np.abs(feedback).max(initial=0.0))


def replay(ctx: Context, flight: list[Hold]) -> tuple[np.ndarray, float] | None:
    """The configuration at the end of the holds, RK4 at each hold's duration / ROLLOUT_SUBSTEPS from the first
    hold's reference state, and the feedback torque's peak; None if the state stops being finite."""
    model = ctx.model
    q, v = np.array(flight[0].q), np.array(flight[0].v)
    peak = 0.0
    with np.errstate(all="ignore"):
        for step in range(len(flight) * ROLLOUT_SUBSTEPS):
            hold, substep = flight[step // ROLLOUT_SUBSTEPS], step % ROLLOUT_SUBSTEPS
            dt = hold.duration / ROLLOUT_SUBSTEPS
            elapsed = substep * dt
            a1, f1 = acceleration(ctx, q, v, hold, elapsed)
            v2 = v + 0.5 * dt * a1
            a2, f2 = acceleration(ctx, pin.integrate(model, q, 0.5 * dt * v), v2, hold, elapsed + 0.5 * dt)
            v3 = v + 0.5 * dt * a2
            a3, f3 = acceleration(ctx, pin.integrate(model, q, 0.5 * dt * v2), v3, hold, elapsed + 0.5 * dt)
            v4 = v + dt * a3
            a4, f4 = acceleration(ctx, pin.integrate(model, q, dt * v3), v4, hold, elapsed + dt)
            q = pin.integrate(model, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            peak = max(peak, f1, f2, f3, f4)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                return None
    return q, peak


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
