"""The three quaternion representations: x = (p, rho) (7,), rho = (x, y, z, w), normalised when used.

They share coordinates and differ (SPEC.md, Table I) in their difference and integration:

* ``quat1``: plain difference (p2 - p1, rho2 - rho1); integration
  (p + R v_lin h, rho^ + 1/2 L(rho^) H omega h).
* ``quat2``: plain difference; integration Log_q(Exp_q(p, rho) exp6(V h)).
* ``quat3``: difference log6(Exp_q(x1)^-1 Exp_q(x2)) (6 rows); integration as quat2.

rho^ = rho / |rho|. Log_q picks the quaternion sign nearest (positive dot product
with) the quaternion it integrates from, so a sequence of steps is continuous.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import GroupDifference, GroupIntegration, Representation
from .lie import normalize_quat, quat_right, quat_tangent, skew


class QuaternionCoordinates(Representation):
    """Shared coordinates (p, rho) and their maps to Pinocchio's tangent."""

    nx = 7

    def pose(self, x):
        unit, _ = normalize_quat(x[3:])
        return pin.XYZQUATToSE3(np.concatenate([x[:3], unit]))

    def tangent_map(self, x):
        unit, _ = normalize_quat(x[3:])
        rotation = pin.Quaternion(unit[3], *unit[:3]).matrix()
        out = np.zeros((6, 7))
        out[:3, :3] = rotation.T
        out[3:, 3:] = 2.0 * quat_tangent(unit).T / np.linalg.norm(x[3:])
        return out

    def chart_jacobian(self, x):
        """(7, 6): dp = R delta_lin, d rho = 1/2 G(rho) delta_ang at a unit quaternion."""
        out = np.zeros((7, 6))
        out[:3, :3] = self.pose(x).rotation
        out[3:, 3:] = 0.5 * quat_tangent(x[3:])
        return out

    def from_pose(self, pose, previous=None):
        x = pin.SE3ToXYZQUAT(pose).copy()
        if previous is not None and np.dot(x[3:], previous[3:]) < 0.0:
            x[3:] *= -1.0
        return x


class PlainQuaternionDifference:
    """Mixin: plain difference x2 - x1 = (p2 - p1, rho2 - rho1), 7 rows, on the raw coordinates.

    The arguments are not normalised here: normalising both makes the 4
    quaternion rows rank-deficient by one at every feasible point (n(a) - n(b)
    has left null vector n(a) when n(a) = n(b)), which stalls Ipopt. Raw
    coordinates keep the rows full rank; integrate's output and the boundary
    poses are unit quaternions, so the difference still compares rotations.
    """

    ndiff = 7

    def difference(self, x1, x2, jacobians=True):
        value = np.asarray(x2 - x1, dtype=float)
        return (value, -np.eye(7), np.eye(7)) if jacobians else (value, None, None)


class Quat1(PlainQuaternionDifference, QuaternionCoordinates):
    """Quaternions #1: plain difference, first-order quaternion integration."""

    name = "quat1"

    def integrate(self, x, twist, h, jacobians=True):
        unit, d_unit = normalize_quat(x[3:])
        rotation = pin.Quaternion(unit[3], *unit[:3]).matrix()
        lin_step, ang_step = twist[:3] * h, twist[3:] * h
        moved = np.concatenate([x[:3] + rotation @ lin_step, unit + 0.5 * quat_tangent(unit) @ ang_step])
        if not jacobians:
            return moved, None, None
        d_dx = np.zeros((7, 7))
        d_dx[:3, :3] = np.eye(3)
        d_dx[:3, 3:] = -rotation @ skew(lin_step) @ (2.0 * quat_tangent(unit).T / np.linalg.norm(x[3:]))
        d_dx[3:, 3:] = (np.eye(4) + 0.5 * quat_right(np.append(ang_step, 0.0))) @ d_unit
        d_dtwist = np.zeros((7, 6))
        d_dtwist[:3, :3] = rotation * h
        d_dtwist[3:, 3:] = 0.5 * quat_tangent(unit) * h
        return moved, d_dx, d_dtwist


class Quat2(PlainQuaternionDifference, GroupIntegration, QuaternionCoordinates):
    """Quaternions #2: plain difference, integration on SE(3)."""

    name = "quat2"


class Quat3(GroupDifference, GroupIntegration, QuaternionCoordinates):
    """Quaternions #3: SE(3) difference (6 rows on 7 coordinates), integration on SE(3)."""

    name = "quat3"
