"""The SE(3) tangent representation: x = xi (6,), linear then angular, pose = exp6(xi)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import GroupDifference, GroupIntegration, Representation
from .lie import jexp6, jlog6


class SE3Tangent(GroupIntegration, GroupDifference, Representation):
    """xi in R^6 with pose = Exp(xi); difference Log(Exp(xi1)^-1 Exp(xi2)); integration Log(Exp(xi) Exp(V h)).

    ``tangent_maps`` is the right Jacobian Jexp6(xi); the chart is singular at
    rotation angle 2 pi. ``from_pose`` returns the canonical log (angle <= pi)
    whatever ``previous`` is: the constraints compare poses, not coordinates.
    """

    name = "se3"
    nx = 6

    def poses(self, xs):
        return [pin.exp6(x) for x in np.asarray(xs, dtype=float)]

    def tangent_maps(self, xs):
        return jexp6(np.asarray(xs, dtype=float))

    def chart_jacobians(self, xs):
        return jlog6(self.poses(xs))

    def from_pose(self, pose, previous=None):
        return pin.log6(pose).vector.copy()

    diagnostic_worse = {"max_rotation_angle_rad": "max", "max_jexp_condition": "max"}

    def diagnostics(self, xs):
        """The largest chart rotation angle |omega(xi)| (the chart folds at 2 pi) and the largest
        condition number of the right Jacobian Jexp6(xi) (2-norm; 1 at xi = 0, 19 at a pure rotation of 1.9 pi, 199 at 1.99 pi, infinite at 2 pi)."""
        xs = np.asarray(xs, dtype=float)
        return {"max_rotation_angle_rad": float(np.max(np.linalg.norm(xs[:, 3:], axis=1))),
                "max_jexp_condition": float(np.max(np.linalg.cond(jexp6(xs))))}
