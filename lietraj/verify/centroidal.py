"""Beyond the grid: the centroidal momentum and the centre of mass against the forces' impulse, ballistic flights."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .context import Context


def centroidal_checks(ctx: Context) -> dict[str, float]:
    """Centroidal consistency, read in the plan's scheme: under Euler the half-step reading of v (the
    momentum over each interval against the impulse of each node's wrench over its hold), under the
    trapezoid the momentum at the nodes against the impulse of a wrench linear over each interval."""
    model, data, r, m, n = ctx.model, ctx.data, ctx.result, ctx.mass, ctx.n
    # the wrench of gravity and the contact forces at node k, about its CoM
    wrench = np.zeros((n, 6))
    wrench[:, :3] = m * ctx.gravity + ctx.forces.sum(axis=1)
    wrench[:, 3:] = np.cross(ctx.positions - ctx.com[:, None, :], ctx.forces).sum(axis=1)
    if ctx.trapezoid:
        momentum = np.array([pin.computeCentroidalMomentum(model, data, q, v).vector for q, v in zip(r.q, r.v)])
        impulse = ctx.steps[:, None] * 0.5 * (wrench[:-1] + wrench[1:])  # over each interval
        # the mean wrench over the two intervals around each interior node, which the CoM's second difference reads
        expected = (impulse[:-1] + impulse[1:]) / (ctx.steps[:-1] + ctx.steps[1:])[:, None]
    else:
        # the momentum over each interval: A_G at the interval's middle configuration times its velocity v_{k+1};
        # the end nodes' own momentum (zero where v = 0) stands for the intervals outside the motion
        momentum = np.zeros((n + 1, 6))
        momentum[0] = pin.computeCentroidalMomentum(model, data, r.q[0], r.v[0]).vector
        momentum[-1] = pin.computeCentroidalMomentum(model, data, r.q[-1], r.v[-1]).vector
        for k in range(n - 1):
            middle = pin.integrate(model, r.q[k], 0.5 * ctx.steps[k] * r.v[k + 1])
            momentum[k + 1] = pin.computeCentroidalMomentum(model, data, middle, r.v[k + 1]).vector
        impulse = ctx.node_steps[:, None] * wrench  # over each node's hold
        expected = wrench[1:-1]
    residual = momentum[1:] - momentum[:-1] - impulse  # each node's (Euler) or interval's (trapezoid) impulse misfit
    inertia = np.zeros((n, 3, 3))
    for k in range(n):
        pin.ccrba(model, data, r.q[k], r.v[k])
        inertia[k] = data.Ig.inertia
    linear = angular = flight = 0.0
    for first, following in ctx.phases:
        nodes = np.arange(first, following if following < n - 1 else len(residual))
        total = np.cumsum(residual[nodes], axis=0)
        linear = max(linear, float(np.linalg.norm(total[:, :3], axis=1).max()) / m)
        spin = np.linalg.solve(inertia[nodes], total[:, 3:, None])[..., 0]
        angular = max(angular, float(np.linalg.norm(spin, axis=1).max()))
        last = following - ctx.trapezoid  # the trapezoid's last interval of a flight holds the landing's force
        if not ctx.contact[first].any() and last - first >= 2:
            flight = max(flight, _ballistic_misfit(ctx.com[first : last + 1], ctx.times[first : last + 1], ctx.gravity))
    # the CoM from q alone: second differences (over unequal steps where they are) against gravity and the forces
    slopes = np.diff(ctx.com, axis=0) / ctx.steps[:, None]
    second = np.diff(slopes, axis=0) / ctx.node_steps[1:-1, None]
    acceleration = np.linalg.norm(second - expected[:, :3] / m, axis=1)
    return {"linear_momentum": linear, "angular_momentum": angular,
            "com_acceleration": float(acceleration.max()) if acceleration.size else 0.0, "ballistic_flight": flight}


def _ballistic_misfit(com: np.ndarray, times: np.ndarray, gravity: np.ndarray) -> float:
    """Largest distance (m) of the CoM positions of a flight (at ``times``) to the best parabola c0 + c1 t + g t^2 / 2."""
    t = times - times[0]
    free = com - 0.5 * np.outer(t**2, gravity)
    basis = np.stack([np.ones_like(t), t], axis=1)
    coefficients = np.linalg.lstsq(basis, free, rcond=None)[0]
    return float(np.linalg.norm(free - basis @ coefficients, axis=1).max())
