"""The three quaternion representations: x = (p, rho) (7,), rho = (x, y, z, w), normalised when used.

They share coordinates and differ (docs/study-settings.md, Table I) in their difference and integration:

* ``quat1``: plain difference (p2 - p1, rho2 - rho1); integration
  (p + R v_lin h, rho^ + 1/2 L(rho^) H omega h), rho^ = rho / |rho|.
* ``quat2``: plain difference; integration Log_q(Exp_q(p, rho) exp6(V h)).
* ``quat3``: difference log6(Exp_q(x1)^-1 Exp_q(x2)) (6 rows); integration as quat2.

Log_q picks the quaternion sign nearest (positive dot product with) the
quaternion it integrates from, so a sequence of steps is continuous.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import GroupDifference, GroupIntegration, PlainDifference, Representation, step_array
from .lie import normalize_quat, quat_matrix, quat_right, quat_tangent, skew


class QuaternionCoordinates(Representation):
    """Shared coordinates (p, rho) and their maps to Pinocchio's tangent."""

    nx = 7
    double_cover = True

    def configs(self, xs):
        xs = np.asarray(xs, dtype=float)
        unit, _, _ = normalize_quat(xs[:, 3:])
        return np.concatenate([xs[:, :3], unit], axis=1)

    def poses(self, xs):
        return [pin.XYZQUATToSE3(q) for q in self.configs(xs)]

    def tangent_maps(self, xs):
        """delta_lin = R^T dp, delta_ang = 2 G(rho^)^T d rho / |rho| (the normalisation's derivative folded in)."""
        xs = np.asarray(xs, dtype=float)
        unit, _, norm = normalize_quat(xs[:, 3:])
        out = np.zeros((len(xs), 6, 7))
        out[:, :3, :3] = quat_matrix(unit).transpose(0, 2, 1)
        out[:, 3:, 3:] = 2.0 * quat_tangent(unit).transpose(0, 2, 1) / norm[:, None, None]
        return out

    def chart_jacobians(self, xs):
        """(n, 7, 6): dp = R delta_lin, d rho = 1/2 G(rho) delta_ang at unit quaternions."""
        out = np.zeros((len(xs), 7, 6))
        out[:, :3, :3] = quat_matrix(xs[:, 3:])
        out[:, 3:, 3:] = 0.5 * quat_tangent(xs[:, 3:])
        return out

    def from_pose(self, pose, previous=None):
        return self.from_poses([pose], None if previous is None else np.asarray(previous, dtype=float)[None])[0]

    def from_poses(self, poses, previous=None):
        """The quaternion sign with a non-negative dot product with ``previous``'s, row by row; without
        ``previous``, the hemisphere w >= 0."""
        xs = np.array([pin.SE3ToXYZQUAT(pose) for pose in poses])
        flip = xs[:, 6] < 0.0 if previous is None else np.einsum("ni,ni->n", xs[:, 3:], previous[:, 3:]) < 0.0
        xs[flip, 3:] *= -1.0
        return xs


def quaternion_norms(xs: np.ndarray) -> np.ndarray:
    """(n,) |rho| of each node's quaternion coordinates."""
    return np.linalg.norm(np.asarray(xs, dtype=float)[:, 3:], axis=1)


class PlainQuaternionDifference(PlainDifference):
    """Mixin: plain difference x2 - x1 = (p2 - p1, rho2 - rho1), 7 rows, on the raw coordinates.

    The arguments are not normalised here: normalising both makes the 4
    quaternion rows rank-deficient by one at every feasible point (n(a) - n(b)
    has left null vector n(a) when n(a) = n(b)), which stalls Ipopt. Raw
    coordinates keep the rows full rank; integrate's output and the boundary
    poses are unit quaternions, so the difference still compares rotations.
    """

    ndiff = 7


    diagnostic_worse = {"min_quaternion_norm": "min", "min_neighbour_alignment": "min"}

    def diagnostics(self, xs):
        """The smallest |rho| over the nodes (the plain difference's rows pass through rho = 0 when a
        sign flips) and the smallest cosine rho_k . rho_k+1 / (|rho_k| |rho_k+1|) between neighbouring
        nodes (1: the same quaternion, -1: a sign change, the same rotation seen from the other hemisphere)."""
        xs = np.asarray(xs, dtype=float)
        norms = quaternion_norms(xs)
        unit = xs[:, 3:] / np.maximum(norms, 1e-300)[:, None]
        alignment = np.einsum("ni,ni->n", unit[1:], unit[:-1])
        return {"min_quaternion_norm": float(np.min(norms)),
                "min_neighbour_alignment": float(np.min(alignment)) if len(alignment) else 1.0}


class Quat1(PlainQuaternionDifference, QuaternionCoordinates):
    """Quaternions #1: plain difference, first-order quaternion integration."""

    name = "quat1"

    def integrate_batch(self, xs, twists, h, jacobians=True):
        xs, twists = np.asarray(xs, dtype=float), np.asarray(twists, dtype=float)
        unit, d_unit, norm = normalize_quat(xs[:, 3:])
        rotation, tangent = quat_matrix(unit), quat_tangent(unit)
        h = step_array(h, len(xs))
        lin_step, ang_step = twists[:, :3] * h[:, 0], twists[:, 3:] * h[:, 0]
        moved = np.concatenate([xs[:, :3] + np.einsum("nij,nj->ni", rotation, lin_step),
                                unit + 0.5 * np.einsum("nij,nj->ni", tangent, ang_step)], axis=1)
        if not jacobians:
            return moved, None, None
        n = len(xs)
        d_dx = np.zeros((n, 7, 7))
        d_dx[:, :3, :3] = np.eye(3)
        d_dx[:, :3, 3:] = -rotation @ skew(lin_step) @ (2.0 * tangent.transpose(0, 2, 1) / norm[:, None, None])
        d_dx[:, 3:, 3:] = (np.eye(4) + 0.5 * quat_right(np.concatenate([ang_step, np.zeros((n, 1))], axis=1))) @ d_unit
        d_dtwist = np.zeros((n, 7, 6))
        d_dtwist[:, :3, :3] = rotation * h
        d_dtwist[:, 3:, 3:] = 0.5 * tangent * h
        return moved, d_dx, d_dtwist


class Quat2(PlainQuaternionDifference, GroupIntegration, QuaternionCoordinates):
    """Quaternions #2: plain difference, integration on SE(3)."""

    name = "quat2"


class Quat3(GroupDifference, GroupIntegration, QuaternionCoordinates):
    """Quaternions #3: SE(3) difference (6 rows on 7 coordinates), integration on SE(3)."""

    diagnostic_worse = {"quaternion_norm_spread": "max", "min_quaternion_norm": "min"}

    def diagnostics(self, xs):
        """max |rho| / min |rho| over the nodes: quat3's rows see only the direction of rho, so its norm
        is free (no row fixes it) and can drift towards 0 or infinity; and the smallest |rho|."""
        norms = quaternion_norms(xs)
        return {"quaternion_norm_spread": float(np.max(norms) / max(np.min(norms), 1e-300)), "min_quaternion_norm": float(np.min(norms))}

    name = "quat3"
