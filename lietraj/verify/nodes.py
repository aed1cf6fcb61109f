"""The checks at the nodes: the base wrench, torques, friction, force bound, contacts, limits, integration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..links import LINK_RADIUS, link_ends
from ..terrain import Terrain, surface_frame
from .context import Context


def node_checks(ctx: Context) -> dict[str, float]:
    model, data, r = ctx.model, ctx.data, ctx.result
    effort = model.effortLimit[6:]
    out = dict.fromkeys(("base_wrench", "torque_excess", "torque_mismatch", "friction_excess", "force_bound_excess",
                         "contact_height", "contact_on_edge", "body_below_ground", "link_below_ground"), 0.0)
    torques = np.zeros((ctx.n, model.nv - 6))  # inverse dynamics with the forces: the torques the checks read
    ends = link_ends(ctx.robot)
    smooth = ctx.terrain.height(ctx.positions[..., :2])[0].reshape(ctx.positions.shape[:2])
    gap = ctx.positions[..., 2] - smooth
    sharp = ctx.terrain.sharp_height(ctx.positions[..., :2]).reshape(ctx.positions.shape[:2])
    out["contact_on_edge"] = float(np.abs(smooth - sharp)[ctx.contact].max(initial=0.0))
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
        origins = np.array([data.oMi[joint].translation for joint in range(model.njoints)])
        heights = origins[:, 2] - ctx.terrain.height(origins[:, :2])[0]
        out["body_below_ground"] = max(out["body_below_ground"], -float(np.min(heights[1:])))
        if ends:  # on flat ground a capsule's lowest point is at one of its ends
            out["link_below_ground"] = max(out["link_below_ground"], LINK_RADIUS - float(np.min(heights[ends])))
        out["base_wrench"] = max(out["base_wrench"], float(np.abs(generalized[:6]).max()))
        out["torque_excess"] = max(out["torque_excess"], float((np.abs(generalized[6:]) - effort).max()))
        out["torque_mismatch"] = max(out["torque_mismatch"], float(np.abs(generalized[6:] - r.tau[k]).max()))
        torques[k] = generalized[6:]
    joints = r.q[:, 7:]
    out["joint_position_excess"] = max(0.0, float(np.max(joints - model.upperPositionLimit[7:])),
                                       float(np.max(model.lowerPositionLimit[7:] - joints)))
    out["joint_velocity_excess"] = max(0.0, float(np.max(np.abs(r.v[:, 6:]) - model.velocityLimit[6:])))
    out["penetration"] = max(0.0, float(-gap.min()))
    out["slip"] = _max_slip(ctx.positions, ctx.contact)
    out["creep"] = _max_creep(ctx.positions, ctx.contact)
    off = np.linalg.norm(np.asarray(r.forces, dtype=float), axis=-1)[~ctx.contact]
    out["force_off_contact"] = float(off.max(initial=0.0))
    recorded = np.asarray(r.positions, dtype=float)
    # a trajectory from elsewhere records no positions (lietraj reads them as zeros): nothing to compare
    out["position_mismatch"] = float(np.linalg.norm(recorded - ctx.positions, axis=-1).max()) if recorded.any() else float("nan")
    # the scheme's rates: Euler's a_k over node k's hold, or the trapezoid's mean of the interval's ends over it
    acceleration, step = (0.5 * (r.a[:-1] + r.a[1:]), ctx.steps) if ctx.trapezoid else (r.a[:-1], ctx.node_steps[:-1])
    out["velocity_integration"] = float(np.abs(r.v[1:] - r.v[:-1] - step[:, None] * acceleration).max())
    out["joint_integration"] = float(np.abs(joints[1:] - joints[:-1] - ctx.steps[:, None] * ctx.interval_velocities()[:, 6:]).max())
    return out | rate_figures(ctx, torques)


def rate_figures(ctx: Context, torques: np.ndarray) -> dict[str, float]:
    """How fast the plan loads its joints and feet (figures, not checks): the largest joint torque change per
    second between two nodes, ``torque_rate`` (N m/s) and ``torque_rate_share`` (1/s, in the joint's effort
    limits per second: a task file's ``torque_rate``), and ``force_rate`` (N/s) the largest change per second
    of a force component of a point in contact at both nodes, or of its last force before it lifts off (a
    task file's ``force_rate`` over h bounds both)."""
    effort = ctx.model.effortLimit[6:]
    torque_rate = np.abs(np.diff(torques, axis=0)) / ctx.steps[:, None]
    share = torque_rate / np.where(effort > 0, effort, np.inf)
    change = np.abs(np.diff(ctx.forces, axis=0)).max(axis=2)  # (ctx.forces: 0 off contact, so a lift-off's is -f_k)
    change = np.where(ctx.contact[:-1], change, 0.0) / ctx.steps[:, None]  # not a touch-down's first force
    return {"torque_rate": float(torque_rate.max(initial=0.0)), "torque_rate_share": float(share.max(initial=0.0)),
            "force_rate": float(change.max(initial=0.0))}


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


def _max_creep(positions: np.ndarray, in_contact: np.ndarray) -> float:
    """Largest horizontal distance of a contact point from where it touched down, over each of its stances
    (a run of nodes it is in contact at): a slip below the per-step bound at every node adds up here."""
    nodes = np.arange(len(in_contact))[:, None]
    touchdown = in_contact & ~np.vstack([np.zeros_like(in_contact[:1]), in_contact[:-1]])
    anchor = np.maximum.accumulate(np.where(touchdown, nodes, 0), axis=0)  # (N+1, P) the node of the last touch-down
    start = positions[anchor, np.arange(in_contact.shape[1]), :2]
    return float(np.linalg.norm(positions[..., :2] - start, axis=-1)[in_contact].max(initial=0.0))
