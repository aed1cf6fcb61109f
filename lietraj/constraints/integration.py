"""Integration between nodes k and k + 1 (k < N) over interval k's step h_k, in the problem's scheme
(:data:`~lietraj.problem.INTEGRATION_FORMS`).

``euler``, semi-implicit Euler (v_{k+1}: the velocity over interval k):

* velocity: v_{k+1} - v_k - hbar_k a_k = 0 (nv rows; constant diagonal blocks), hbar_k = (h_{k-1} + h_k) / 2
  the time between the middles of the intervals around node k (h_k where the steps are equal;
  :attr:`~lietraj.problem.Problem.node_steps`);
* base: x_{k+1} (-) (x_k (+) h_k V_{k+1}) = 0 in the representation's difference (ndiff rows;
  dense blocks against x_k, the base twist V_{k+1} and x_{k+1}; the value pass keeps the
  representation's chain for the Jacobian at the same state);
* joint: s_{k+1} - s_k - h_k v_{k+1, joints} = 0 (nj rows; constant diagonal blocks).

``trapezoid``, the trapezoidal rule (v_k: the velocity at node k), each rate the mean of its two ends:
v_{k+1} - v_k - h_k (a_k + a_{k+1}) / 2, x_{k+1} (-) (x_k (+) h_k (V_k + V_{k+1}) / 2) (the same chain with
the mean twist: half its twist block to each end) and s_{k+1} - s_k - h_k (v_k + v_{k+1})_joints / 2.

Where a phase's duration is a decision, each row also has a column on the durations its steps read.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, StepColumns, LinearDifference, interval_rows, mean


def trapezoid(layout: Layout) -> bool:
    """Whether the problem integrates with the trapezoidal rule."""
    return layout.problem.formulation.integration == "trapezoid"


def rate_ends(layout: Layout, cols: np.ndarray) -> tuple[np.ndarray, ...]:
    """Under the trapezoid, a rate's columns at each interval's two ends, node k's and node k + 1's
    ((N, size) each, from ``cols`` (N+1, size)); under Euler none (the caller gives its one)."""
    return (cols[:-1], cols[1:]) if trapezoid(layout) else ()


class IntegrationStep(LinearDifference):
    """y_{k+1} - y_k - h w = 0 per interval, ``columns`` giving the columns of y_{k+1}, y_k and w's ends."""

    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return interval_rows(layout, cls.columns(layout)[0].shape[1])


class VelocityIntegration(IntegrationStep):
    """v_{k+1} - v_k - hbar_k a_k = 0 (``euler``, hbar_k = (h_{k-1} + h_k) / 2) or
    v_{k+1} - v_k - h_k (a_k + a_{k+1}) / 2 = 0 (``trapezoid``) per interval k = 0 .. N - 1 (nv rows)."""

    name = "velocity_integration"

    def steps(self, steps: np.ndarray, node_steps: np.ndarray) -> np.ndarray:
        return steps if trapezoid(self.layout) else node_steps[:-1]

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        return layout.vel_idx[1:], layout.vel_idx[:-1], rate_ends(layout, layout.acc_idx) or (layout.acc_idx[:-1],)


class JointIntegration(IntegrationStep):
    """s_{k+1} - s_k - h_k v_{k+1, joints} = 0 (``euler``) or s_{k+1} - s_k - h_k (v_k + v_{k+1})_joints / 2 = 0
    (``trapezoid``) per interval k = 0 .. N - 1 (nj rows)."""

    name = "joint_integration"

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        velocity = layout.vel_idx[:, 6:]
        return layout.joint_idx[1:], layout.joint_idx[:-1], rate_ends(layout, velocity) or (velocity[1:],)


class BaseIntegration(Constraint):
    """x_{k+1} (-) (x_k (+) h_k V) = 0 per interval k = 0 .. N - 1 (ndiff rows), V the base twist
    V_{k+1} (``euler``) or (V_k + V_{k+1}) / 2 (``trapezoid``)."""

    name = "base_integration"
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return interval_rows(layout, layout.rep.ndiff)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        base, twist = layout.base_idx, layout.vel_idx[:, :6]
        self.twist_cols = rate_ends(layout, twist) or (twist[1:],)
        self.blocks = [pattern.add(rows, cols) for cols in (base[:-1], *self.twist_cols, base[1:])]
        self.sensitivity = layout.problem.step_sensitivity
        self.durations = StepColumns(pattern, layout, rows, self.sensitivity != 0)

    def twists(self, z: np.ndarray) -> np.ndarray:
        """(N, 6) each interval's twist: V_{k+1}, or the trapezoid's (V_k + V_{k+1}) / 2."""
        return mean([z[cols] for cols in self.twist_cols])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        chain = self.layout.rep.integration_chain(ws.x, self.twists(z), ws.steps)
        ws.kept[self.name] = chain  # for the Jacobian at this state
        out[self.rows] = chain.residual

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        """The blocks of x_k, the twists and x_{k+1} (each twist its share of the mean's); by a step h_k,
        since the row reads h_k w_k only (w_k the interval's twist), d/dh_k = (d/dw_k) w_k / h_k."""
        twists = self.twists(z)
        by_x, by_twist, by_next = self.layout.rep.integration_residuals(ws.x, twists, ws.steps, tangents=ws.tangent,
                                                                         chain=ws.kept.get(self.name))[1:]
        share = 1.0 / len(self.twist_cols)
        for block, part in zip(self.blocks, (by_x, *[by_twist * share] * len(self.twist_cols), by_next)):
            block.write(data, part)
        if self.durations.block is not None:
            by_step = np.einsum("kij,kj->ki", by_twist, twists) / ws.steps[:, None]
            self.durations.write(data, by_step, self.sensitivity)
