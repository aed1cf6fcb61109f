"""The interface every floating-base representation implements, and shared Lie helpers.

Conventions (all representations):

* A base pose is a ``pin.SE3`` ``M = (R, p)``: world_R_base, base position in world.
* Pinocchio's local base tangent is ``delta = (delta_lin, delta_ang)`` (6,), linear
  first, with ``pose(x + dx) ~ pose(x) * exp6(tangent_map(x) @ dx)``.
* A body twist ``V`` (6,) is Pinocchio's free-flyer velocity ``v[:6]``.
* Quaternions are stored x, y, z, w (Pinocchio's order).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from .lie import inverse_adjoint, jexp6, jlog6


class Representation(ABC):
    """A floating-base space: coordinates x (``nx``,), its difference (``ndiff`` rows) and integration.

    Subclasses implement ``pose``, ``tangent_map``, ``from_pose``, ``integrate``
    and ``difference``; every Jacobian they return is analytic.
    """

    name: str
    nx: int
    ndiff: int

    @abstractmethod
    def pose(self, x: np.ndarray) -> pin.SE3:
        """world_M_base for coordinates x (quaternions normalised)."""

    @abstractmethod
    def tangent_map(self, x: np.ndarray) -> np.ndarray:
        """(6, nx) T with pose(x + dx) ~ pose(x) exp6(T dx)."""

    @abstractmethod
    def from_pose(self, pose: pin.SE3, previous: np.ndarray | None = None) -> np.ndarray:
        """Coordinates of ``pose``; where several exist, the one nearest ``previous``."""

    @abstractmethod
    def integrate(self, x: np.ndarray, twist: np.ndarray, h: float, jacobians: bool = True) -> tuple:
        """(x', dx'/dx (nx, nx), dx'/dtwist (nx, 6)): x moved by body twist ``twist`` for time h.

        With ``jacobians=False`` the two Jacobians are None (the value-only path).
        """

    @abstractmethod
    def difference(self, x1: np.ndarray, x2: np.ndarray, jacobians: bool = True) -> tuple:
        """(x2 - x1 in this space (ndiff,), its Jacobians w.r.t. x1 and x2, each (ndiff, nx)), or None."""

    def config(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio's free-flyer configuration (7,): position, quaternion x, y, z, w."""
        return pin.SE3ToXYZQUAT(self.pose(x))

    def integration_residual(self, x: np.ndarray, twist: np.ndarray, x_next: np.ndarray, h: float, jacobians: bool = True) -> tuple:
        """difference(integrate(x, twist h), x_next) and its Jacobians w.r.t. x, twist, x_next (or None)."""
        moved, d_moved_dx, d_moved_dtwist = self.integrate(x, twist, h, jacobians)
        residual, d_dmoved, d_dnext = self.difference(moved, x_next, jacobians)
        if not jacobians:
            return residual, None, None, None
        return residual, d_dmoved @ d_moved_dx, d_dmoved @ d_moved_dtwist, d_dnext

    def __repr__(self) -> str:
        return f"<representation {self.name}: {self.nx} coordinates, {self.ndiff} difference rows>"


class GroupIntegration:
    """Mixin: integrate on SE(3), x' = chart(pose(x) exp6(V h)), for se3, quat2, quat3.

    The class provides ``chart_jacobian(x)``: (nx, 6) d x / d delta, the
    derivative of the coordinates under a local perturbation of the pose.
    """

    def integrate(self, x, twist, h, jacobians=True):
        step = np.asarray(twist) * h
        moved_pose = self.pose(x) * pin.exp6(step)
        moved = self.from_pose(moved_pose, previous=x)
        if not jacobians:
            return moved, None, None
        chart = self.chart_jacobian(moved)
        return moved, chart @ inverse_adjoint(step) @ self.tangent_map(x), chart @ jexp6(step) * h


class GroupDifference:
    """Mixin: difference on SE(3), log6(pose(x1)^-1 pose(x2)), 6 rows, for se3 and quat3.

    With group integration too, difference(integrate(x, V h), x') is
    log6(exp6(V h)^-1 pose(x)^-1 pose(x')) exactly (exp6 inverts log6 at every
    angle), so the residual is evaluated in that form: one log instead of two.
    """

    ndiff = 6

    def integration_residual(self, x, twist, x_next, h, jacobians=True):
        step = np.asarray(twist) * h
        pose, pose_next, motion = self.pose(x), self.pose(x_next), pin.exp6(step)
        relative = motion.actInv(pose.actInv(pose_next))
        residual = pin.log6(relative).vector
        if not jacobians:
            return residual, None, None, None
        jlog = jlog6(relative)
        d_dx = -jlog @ pose_next.actInv(pose).action @ self.tangent_map(x)
        d_dtwist = -jlog @ relative.inverse().action @ jexp6(step) * h
        return residual, d_dx, d_dtwist, jlog @ self.tangent_map(x_next)

    def difference(self, x1, x2, jacobians=True):
        relative = self.pose(x1).actInv(self.pose(x2))
        if not jacobians:
            return pin.log6(relative).vector, None, None
        jlog = jlog6(relative)
        d_dx2 = jlog @ self.tangent_map(x2)
        d_dx1 = -jlog @ relative.inverse().action @ self.tangent_map(x1)
        return pin.log6(relative).vector, d_dx1, d_dx2
