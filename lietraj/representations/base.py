"""The interface every floating-base representation implements.

Conventions (all representations):

* A base pose is a ``pin.SE3`` ``M = (R, p)``: world_R_base, base position in world.
* Pinocchio's local base tangent is ``delta = (delta_lin, delta_ang)`` (6,), linear
  first, with ``pose(x + dx) ~ pose(x) * exp6(tangent_map(x) @ dx)``.
* A body twist ``V`` (6,) is Pinocchio's free-flyer velocity ``v[:6]``.
* Quaternions are stored x, y, z, w (Pinocchio's order).

The work is done on stacks of nodes (``*_batch`` methods, arrays with a
leading node axis); the single-node methods are thin wrappers for users and tests.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from .lie import actions, jexp6, jlog6


class IntegrationChain:
    """The value pass of the integration residuals along a chain of nodes (``residual``, (n, ndiff)) and
    whatever a representation keeps from it for the Jacobians at the same nodes."""

    def __init__(self, residual: np.ndarray, **kept):
        self.residual = residual
        self.kept = kept


class Representation(ABC):
    """A floating-base space: coordinates x (``nx``,), its difference (``ndiff`` rows) and integration."""

    name: str
    nx: int
    ndiff: int
    #: The coordinates hold a unit quaternion: q and -q are the same pose.
    double_cover: bool = False
    #: The figures of :meth:`diagnostics`, each with the direction in which it nears the chart's
    #: singularity ("max": larger is worse, "min": smaller is worse).
    diagnostic_worse: dict[str, str] = {}

    def diagnostics(self, xs: np.ndarray) -> dict[str, float]:
        """How near the nodes' coordinates xs (n, nx) are to where this chart fails: the worst node's
        figure of each of :attr:`diagnostic_worse`, cheap enough for every Ipopt iterate."""
        return {}

    @abstractmethod
    def poses(self, xs: np.ndarray) -> list[pin.SE3]:
        """world_M_base of each row of xs (n, nx), quaternions normalised."""

    @abstractmethod
    def tangent_maps(self, xs: np.ndarray) -> np.ndarray:
        """(n, 6, nx) T with pose(x + dx) ~ pose(x) exp6(T dx)."""

    @abstractmethod
    def from_pose(self, pose: pin.SE3, previous: np.ndarray | None = None) -> np.ndarray:
        """Coordinates of ``pose``; where several exist, the one nearest ``previous``."""

    @abstractmethod
    def integrate_batch(self, xs: np.ndarray, twists: np.ndarray, h: float | np.ndarray, jacobians: bool = True) -> tuple:
        """(x' (n, nx), dx'/dx (n, nx, nx), dx'/dtwist (n, nx, 6)): each x moved by its body twist for time h
        (one step, or one per row: :func:`step_array`).

        With ``jacobians=False`` the Jacobians are None (the value-only path).
        """

    @abstractmethod
    def difference_batch(self, xs1: np.ndarray, xs2: np.ndarray, jacobians: bool = True,
                         tangents: tuple[np.ndarray, np.ndarray] | None = None) -> tuple:
        """(x2 - x1 in this space (n, ndiff), its Jacobians w.r.t. x1 and x2 (n, ndiff, nx)), or None.

        ``tangents``: the tangent maps of xs1 and xs2, if the caller has them already.
        """

    def from_poses(self, poses: list[pin.SE3], previous: np.ndarray | None = None) -> np.ndarray:
        """(n, nx) coordinates of each pose (where several exist, the one nearest the same row of ``previous``)."""
        rows = [None] * len(poses) if previous is None else previous
        return np.array([self.from_pose(pose, previous=x) for pose, x in zip(poses, rows)])

    def configs(self, xs: np.ndarray) -> np.ndarray:
        """(n, 7) Pinocchio free-flyer configurations: position, quaternion x, y, z, w."""
        return np.array([pin.SE3ToXYZQUAT(pose) for pose in self.poses(xs)])

    def integration_chain(self, xs: np.ndarray, twists: np.ndarray, h: float | np.ndarray) -> IntegrationChain:
        """The residuals of :meth:`integration_residuals` without Jacobians, with what their Jacobians reuse."""
        return IntegrationChain(self.integration_residuals(xs, twists, h, jacobians=False)[0])

    def integration_residuals(self, xs: np.ndarray, twists: np.ndarray, h: float | np.ndarray, jacobians: bool = True,
                              tangents: np.ndarray | None = None, chain: IntegrationChain | None = None) -> tuple:
        """Along a chain of nodes xs (n+1, nx) with twists (n, 6): row k is difference(integrate(x_k, V_k h),
        x_k+1); and its Jacobians w.r.t. x_k, V_k, x_k+1 (or None).

        ``tangents``: the tangent maps of xs, if the caller has them already (the
        representations whose residual uses them then skip recomputing them).
        ``chain``: :meth:`integration_chain` of the same arguments, if the caller has it
        (the representations that keep something in it then skip that work).
        """
        moved, d_moved_dx, d_moved_dtwist = self.integrate_batch(xs[:-1], twists, h, jacobians)
        residual, d_dmoved, d_dnext = self.difference_batch(moved, xs[1:], jacobians)
        if not jacobians:
            return residual, None, None, None
        return residual, d_dmoved @ d_moved_dx, d_dmoved @ d_moved_dtwist, d_dnext

    # single-node conveniences -------------------------------------------------------------------
    def pose(self, x: np.ndarray) -> pin.SE3:
        return self.poses(np.asarray(x, dtype=float)[None])[0]

    def config(self, x: np.ndarray) -> np.ndarray:
        return self.configs(np.asarray(x, dtype=float)[None])[0]

    def tangent_map(self, x: np.ndarray) -> np.ndarray:
        return self.tangent_maps(np.asarray(x, dtype=float)[None])[0]

    def integrate(self, x, twist, h, jacobians=True):
        return _first(self.integrate_batch(_row(x), _row(twist), h, jacobians))

    def difference(self, x1, x2, jacobians=True):
        return _first(self.difference_batch(_row(x1), _row(x2), jacobians))

    def integration_residual(self, x, twist, x_next, h, jacobians=True):
        chain = np.stack([np.asarray(x, dtype=float), np.asarray(x_next, dtype=float)])
        return _first(self.integration_residuals(chain, _row(twist), h, jacobians))

    def __repr__(self) -> str:
        return f"<representation {self.name}: {self.nx} coordinates, {self.ndiff} difference rows>"


def _row(x) -> np.ndarray:
    return np.asarray(x, dtype=float)[None]


def _first(parts: tuple) -> tuple:
    return tuple(None if p is None else p[0] for p in parts)


def step_array(h: float | np.ndarray, n: int) -> np.ndarray:
    """The step of each of n rows as an (n, 1, 1) array (or (1, 1, 1)): ``h`` is one step for all rows
    or one per row (a problem whose phases have their own steps)."""
    steps = np.asarray(h, dtype=float).reshape(-1, 1, 1)
    if len(steps) not in (1, n):
        raise ValueError(f"{len(steps)} steps for {n} rows")
    return steps


def _steps(twists: np.ndarray, h: float | np.ndarray) -> tuple[np.ndarray, list[pin.SE3]]:
    steps = np.asarray(twists, dtype=float) * step_array(h, len(twists))[:, 0]
    return steps, [pin.exp6(step) for step in steps]


class PlainDifference:
    """Mixin: difference x2 - x1 on the raw coordinates (ndiff = nx rows), Jacobians -I and I."""

    def difference_batch(self, xs1, xs2, jacobians=True, tangents=None):
        value = np.asarray(xs2, dtype=float) - xs1
        if not jacobians:
            return value, None, None
        eye = np.broadcast_to(np.eye(self.nx), (len(value), self.nx, self.nx))
        return value, -eye, eye

    def integration_residuals(self, xs, twists, h, jacobians=True, tangents=None, chain=None):
        """x_k+1 - integrate(x_k, V_k h): the difference's Jacobians are -I and I, so no products."""
        moved, d_moved_dx, d_moved_dtwist = self.integrate_batch(xs[:-1], twists, h, jacobians)
        residual = xs[1:] - moved
        if not jacobians:
            return residual, None, None, None
        return residual, -d_moved_dx, -d_moved_dtwist, np.broadcast_to(np.eye(self.nx), d_moved_dx.shape)


class GroupIntegration:
    """Mixin: integrate on SE(3), x' = chart(pose(x) exp6(V h)), for se3, quat2, quat3.

    The class provides ``chart_jacobians(xs)``: (n, nx, 6) d x / d delta, the
    derivative of the coordinates under a local perturbation of the pose.
    """

    def integrate_batch(self, xs, twists, h, jacobians=True):
        steps, motions = _steps(twists, h)
        moved = self.from_poses([pose * motion for pose, motion in zip(self.poses(xs), motions)], xs)
        if not jacobians:
            return moved, None, None
        chart = self.chart_jacobians(moved)
        inverse_motions = actions([motion.inverse() for motion in motions])
        return moved, chart @ inverse_motions @ self.tangent_maps(xs), chart @ jexp6(steps) * step_array(h, len(xs))


class GroupDifference:
    """Mixin: difference on SE(3), log6(pose(x1)^-1 pose(x2)), 6 rows, for se3 and quat3.

    With group integration too, difference(integrate(x, V h), x') is
    log6(exp6(V h)^-1 pose(x)^-1 pose(x')) exactly (exp6 inverts log6 at every
    angle), so the residual is evaluated in that form: one log instead of two.
    """

    ndiff = 6

    def difference_batch(self, xs1, xs2, jacobians=True, tangents=None):
        relative = [a.actInv(b) for a, b in zip(self.poses(xs1), self.poses(xs2))]
        value = np.array([pin.log6(r).vector for r in relative])
        if not jacobians:
            return value, None, None
        jlog = jlog6(relative, value)
        tangent1, tangent2 = tangents or (self.tangent_maps(xs1), self.tangent_maps(xs2))
        d_dx1 = -jlog @ actions([r.inverse() for r in relative]) @ tangent1
        return value, d_dx1, jlog @ tangent2

    def integration_chain(self, xs, twists, h):
        """Keeps the steps V h, the poses and the relative poses exp6(V h)^-1 M_k^-1 M_k+1."""
        steps, motions = _steps(twists, h)
        poses = self.poses(xs)
        relative = [m.actInv(a.actInv(b)) for m, a, b in zip(motions, poses[:-1], poses[1:])]
        residual = np.array([pin.log6(r).vector for r in relative])
        return IntegrationChain(residual, steps=steps, poses=poses, relative=relative)

    def integration_residuals(self, xs, twists, h, jacobians=True, tangents=None, chain=None):
        chain = self.integration_chain(xs, twists, h) if chain is None else chain
        residual = chain.residual
        if not jacobians:
            return residual, None, None, None
        steps, poses, relative = chain.kept["steps"], chain.kept["poses"], chain.kept["relative"]
        poses, poses_next = poses[:-1], poses[1:]
        jlog = jlog6(relative, residual)
        tangents = self.tangent_maps(xs) if tangents is None else tangents
        d_dx = -jlog @ actions([b.actInv(a) for a, b in zip(poses, poses_next)]) @ tangents[:-1]
        d_dtwist = -jlog @ actions([r.inverse() for r in relative]) @ jexp6(steps) * step_array(h, len(steps))
        return residual, d_dx, d_dtwist, jlog @ tangents[1:]
