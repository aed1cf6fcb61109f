"""The checks at the boundaries: the start and target configurations, v = 0 at both ends."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..result import Result
from .context import Context


def pose_error(q: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """(base position error m, largest of base rotation error and joint errors rad) of q against reference."""
    pose, ref = pin.XYZQUATToSE3(q[:7]), pin.XYZQUATToSE3(reference[:7])
    rotation = float(np.linalg.norm(pin.log3(ref.rotation.T @ pose.rotation)))
    joints = float(np.abs(q[7:] - reference[7:]).max()) if len(q) > 7 else 0.0
    return float(np.linalg.norm(pose.translation - ref.translation)), max(rotation, joints)


def boundary_checks(ctx: Context) -> dict[str, float]:
    r = ctx.result
    out = {"end_velocity": float(max(np.abs(r.v[0]).max(), np.abs(r.v[-1]).max()))}
    for end, node in (("start", 0), ("target", -1)):
        reference = getattr(r, f"{end}_q", None)
        if reference is None or np.size(reference) != ctx.model.nq:
            out[f"{end}_position"] = out[f"{end}_rotation"] = np.nan
        else:
            out[f"{end}_position"], out[f"{end}_rotation"] = pose_error(r.q[node], np.asarray(reference, dtype=float))
    return out


def target_error(result: Result, target_q: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of the final base pose against the target."""
    final = pin.XYZQUATToSE3(result.q[-1][:7])
    target = pin.XYZQUATToSE3(target_q[:7])
    return float(np.linalg.norm(final.translation - target.translation)), float(
        np.linalg.norm(pin.log3(target.rotation.T @ final.rotation))
    )
