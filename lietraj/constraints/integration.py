"""Integration between nodes k and k + 1 (k < N), semi-implicit Euler with interval k's step h_k.

* velocity: v_{k+1} - v_k - hbar_k a_k = 0 (nv rows; constant diagonal blocks), hbar_k = (h_{k-1} + h_k) / 2
  the time between the middles of the intervals around node k (h_k where the steps are equal;
  :attr:`~lietraj.problem.Problem.node_steps`);
* base: x_{k+1} (-) (x_k (+) h_k V_{k+1}) = 0 in the representation's difference (ndiff rows;
  dense blocks against x_k, the base twist V_{k+1} and x_{k+1}; the value pass keeps the
  representation's chain for the Jacobian at the same state);
* joint: s_{k+1} - s_k - h_k v_{k+1, joints} = 0 (nj rows; constant diagonal blocks).

Where a phase's duration is a decision, each row also has a column on the durations its steps read.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, DurationColumns, LinearDifference, interval_rows


class EulerStep(LinearDifference):
    """y_{k+1} - y_k - h w = 0 per interval, ``columns`` giving the columns of y_{k+1}, y_k and w, and
    ``terms`` their values as views of the workspace's node arrays."""

    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return interval_rows(layout, cls.columns(layout)[0].shape[1])


class VelocityIntegration(EulerStep):
    name = "velocity_integration"

    @classmethod
    def steps(cls, steps: np.ndarray, node_steps: np.ndarray) -> np.ndarray:
        return node_steps[:-1]

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, None | np.ndarray]:
        return layout.vel_idx[1:], layout.vel_idx[:-1], layout.acc_idx[:-1]

    def terms(self, ws: Workspace, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return ws.v[1:], ws.v[:-1], ws.a[:-1]


class BaseIntegration(Constraint):
    name = "base_integration"
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return interval_rows(layout, layout.rep.ndiff)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        base, vel = layout.base_idx, layout.vel_idx
        self.blocks = [pattern.add(rows, cols) for cols in (base[:-1], vel[1:, :6], base[1:])]
        self.sensitivity = layout.problem.step_sensitivity
        self.durations = DurationColumns(pattern, layout, rows, self.sensitivity != 0)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        lay = self.layout
        chain = lay.rep.integration_chain(ws.x, z[lay.vel_idx[1:, :6]], ws.steps)
        ws.kept[self.name] = chain  # for the Jacobian at this state
        out[self.rows] = chain.residual

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        """The blocks of x_k, V_{k+1} and x_{k+1}; by a step h_k, since the row reads h_k V_{k+1} only,
        d/dh_k = (d/dV_{k+1}) V_{k+1} / h_k."""
        lay = self.layout
        twists = z[lay.vel_idx[1:, :6]]
        parts = lay.rep.integration_residuals(ws.x, twists, ws.steps, tangents=ws.tangent, chain=ws.kept.get(self.name))[1:]
        for block, part in zip(self.blocks, parts):
            block.write(data, part)
        if self.durations.block is not None:
            by_step = np.einsum("kij,kj->ki", parts[1], twists) / ws.steps[:, None]
            self.durations.write(data, by_step, self.sensitivity)


class JointIntegration(EulerStep):
    name = "joint_integration"

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, None | np.ndarray]:
        return layout.joint_idx[1:], layout.joint_idx[:-1], layout.vel_idx[1:, 6:]

    def terms(self, ws: Workspace, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return ws.s[1:], ws.s[:-1], ws.v[1:, 6:]
