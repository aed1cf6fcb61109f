"""The reach check's linear programmes (:mod:`lietraj.reach`): at a stance pose, the largest t for which the joint
speed limits and contact force limits give t times the flight's (vertical, angular) momentum needs, solved by scipy's
HiGHS, many poses as one block-diagonal LP."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy import sparse
from scipy.optimize import linprog

from .problem import Problem

#: The LP's cap on t (the needs may be tiny).
MOST_RATIO = 100.0
#: How near (relative) the batched LP's t must be to the best for the pose to be solved alone (:func:`first_best`):
#: well above the difference between the batch's t and the pose's own LP's (at most 3e-9 on the shipped flips).
NEAR = 1e-6


def momentum_lp(problem: Problem, q: np.ndarray, points: tuple[str, ...], hbar: float, needs: tuple[float, float],
                axis: np.ndarray, sign: float, landing: bool) -> tuple[float, str]:
    """The largest t (at most :data:`MOST_RATIO`) with which the flight's (vertical, angular) momentum can be
    t times ``needs`` at the stance pose q (module docstring), and what bound it; t = 0 if none is feasible."""
    return _solve(problem, stance_programmes(problem, [q], points, (hbar,), [needs], axis, sign, landing)[0][0])


@dataclass(frozen=True)
class Programme:
    """One LP of :func:`momentum_lp` in linprog's terms, x = [v (nv), f (3 nc), t]: maximise t subject to
    ``upper`` x <= ``rhs``, ``equal`` x = 0 (the contact points at rest) and ``bounds``."""

    upper: np.ndarray
    rhs: np.ndarray
    equal: np.ndarray
    bounds: np.ndarray


def stance_programmes(problem: Problem, qs: list[np.ndarray], points: tuple[str, ...], hbars: tuple[float, ...],
                      needs: list[tuple[float, float]], axis: np.ndarray, sign: float,
                      landing: bool) -> list[list[Programme]]:
    """:func:`momentum_lp`'s LP at each stance pose ``qs[i]`` with ``needs[i]``, for each of ``hbars`` (each pose's
    kinematics read once)."""
    robot = problem.robot
    model, data = robot.model, robot.model.createData()
    nv, nc = model.nv, len(points)
    ids = [robot.frame_id(point) for point in points]
    side, weight, force, flat = (-1.0 if landing else 1.0), robot.weight, problem.force_limit, problem.terrain.flat
    pyramid = []
    if flat:  # the pyramid |f_x|, |f_y| <= mu f_z; elsewhere only |f_i| <= F
        for i in range(nc):
            for k in (0, 1):
                for s in (1.0, -1.0):
                    row = np.zeros(nv + 3 * nc + 1)
                    row[nv + 3 * i + k], row[nv + 3 * i + 2] = s, -problem.mu
                    pyramid.append(row)
    speeds = [(-np.inf, np.inf)] * 6 + [(-s, s) for s in model.velocityLimit[6:]]
    forces = [(-force, force), (-force, force), (0.0 if flat else -force, force)] * nc
    bounds = np.array(speeds + forces + [(-np.inf, MOST_RATIO)])
    found = []
    for q, need in zip(qs, needs):
        centroidal = pin.computeCentroidalMap(model, data, q)
        com = data.com[0].copy()
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        contact = np.vstack([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED)[:3] for i in ids])
        contact = _row_basis(contact)
        equal = np.hstack([contact, np.zeros((len(contact), 3 * nc + 1))])
        levers = np.concatenate([sign * axis @ pin.skew(data.oMf[i].translation - com) for i in ids])
        found.append([])
        for hbar in hbars:  # the flight's momentum: A_g v + side hbar (sum f - m g, sum r x f)
            vertical = np.zeros(nv + 3 * nc + 1)
            vertical[:nv] = centroidal[2]
            vertical[nv + 2:nv + 3 * nc:3] = side * hbar
            angular = np.zeros_like(vertical)
            angular[:nv] = sign * axis @ centroidal[3:]
            angular[nv:nv + 3 * nc] = side * hbar * levers
            # take-off: p_z = vertical - hbar m g >= t need; landing: -p_z = -(vertical + hbar m g) >= t need
            upper = np.array([np.append(-side * vertical[:-1], need[0]), np.append(-angular[:-1], need[1]), *pyramid])
            found[-1].append(Programme(upper, np.array([-hbar * weight, 0.0] + [0.0] * len(pyramid)), equal, bounds))
    return found


def _solve(problem: Problem, programme: Programme) -> tuple[float, str]:
    """The programme's t and what bound it (:func:`_binding`); t = 0 if none is feasible."""
    objective = np.zeros(programme.upper.shape[1])
    objective[-1] = -1.0
    result = linprog(objective, A_ub=programme.upper, b_ub=programme.rhs, A_eq=programme.equal,
                     b_eq=np.zeros(len(programme.equal)), bounds=programme.bounds, method="highs")
    if result.status != 0:
        return 0.0, "no pose that holds the feet"
    nv = problem.robot.model.nv
    return float(result.x[-1]), _binding(problem, result, nv, (programme.upper.shape[1] - nv - 1) // 3)


def _row_basis(rows: np.ndarray) -> np.ndarray:
    """``rows``, or an orthonormal basis of their span when they are dependent (a flat foot's four corners: rank 6
    of 12): the same constraint ``rows @ v = 0``, on which HiGHS does not fail (with the dependent rows it failed on
    11 to 33 % of the G1's LPs, "model status Unknown", each then counted as t = 0)."""
    _, singular, basis = np.linalg.svd(rows)
    rank = int(np.count_nonzero(singular > singular[0] * max(rows.shape) * np.finfo(float).eps))
    return rows if rank == len(rows) else basis[:rank]


def batch_ratios(problem: Problem, programmes: list[Programme]) -> np.ndarray:
    """Each programme's t, from one LP: their block-diagonal union, maximising the sum of the t's. The blocks are
    independent, so each t is its own LP's, and one call spares scipy's set-up, most of a small LP's time. One by
    one (:func:`_solve`) if that LP fails (a block infeasible: its t 0, the others still their own)."""
    ends = np.cumsum([programme.upper.shape[1] for programme in programmes]) - 1
    objective = np.zeros(ends[-1] + 1)
    objective[ends] = -1.0
    result = linprog(objective, A_ub=sparse.block_diag([p.upper for p in programmes], format="csr"),
                     b_ub=np.concatenate([p.rhs for p in programmes]),
                     A_eq=sparse.block_diag([p.equal for p in programmes], format="csr"),
                     b_eq=np.zeros(sum(len(p.equal) for p in programmes)),
                     bounds=np.vstack([p.bounds for p in programmes]), method="highs")
    if result.status != 0:
        return np.array([_solve(problem, programme)[0] for programme in programmes])
    return result.x[ends]


def first_best(problem: Problem, programmes: list[Programme]) -> tuple[int, float, str]:
    """(i, t, binding) of the first programme with the largest t, as solving each alone (:func:`_solve`) finds it:
    the first alone, and short of the cap (which none can pass) all in one LP (:func:`batch_ratios`), those within
    :data:`NEAR` of the best again alone, so that round-off breaks near ties (mirror poses) as it would one by one."""
    best = (0, *_solve(problem, programmes[0]))
    if best[1] >= MOST_RATIO:
        return best
    ratios = batch_ratios(problem, programmes)
    near = np.flatnonzero(ratios >= ratios.max() - NEAR * max(1.0, abs(ratios.max())))
    for i in near[near > 0]:
        ratio, binding = _solve(problem, programmes[i])
        if ratio > best[1]:
            best = (int(i), ratio, binding)
        if ratio >= MOST_RATIO:
            break
    return best


def _binding(problem: Problem, result, nv: int, nc: int) -> str:
    """The limits that bind the LP's optimum, by how much t grows per fraction that each limit grows
    (its elasticity, from HiGHS's duals): the joints' speed limits and the contact force limit."""
    model = problem.robot.model
    gain = result.lower.marginals - result.upper.marginals  # dt / d(bound), both bounds moved out
    speeds = model.velocityLimit[6:] * gain[6:nv]
    forces = slice(nv, nv + 3 * nc)  # each component's upper bound is F, f_x's and f_y's lower -F (f_z's too off flat ground)
    pulled = result.lower.marginals[forces].reshape(nc, 3)
    force = problem.force_limit * (-result.upper.marginals[forces].sum() + pulled[:, :2 if problem.terrain.flat else 3].sum())
    joint_of = {model.joints[j].idx_v: model.names[j] for j in range(2, model.njoints)}
    parts = sorted(((float(e), joint_of.get(6 + j, f"v[{6 + j}]"), model.velocityLimit[6 + j]) for j, e in enumerate(speeds)),
                   reverse=True)
    total = sum(e for e, _, _ in parts) + force
    if total <= 1e-9:
        return "neither limit (the needs are met at the cap)"
    named = [f"{name} ({limit:g} rad/s)" for e, name, limit in parts if e >= 0.1 * total][:4]
    text = ("the speed limits of " + ", ".join(named)) if named else ""
    if force >= 0.1 * total:
        text += (" and " if text else "") + f"the contact force limit ({problem.force_limit:.0f} N a point)"
    return text or "many limits, none by more than a tenth"
