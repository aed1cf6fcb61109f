"""Upside down: at the chosen nodes the base's up axis points below the horizon, R_zz <= 0 (one row each).

The row that makes a flip a flip (``Problem.upside_down_nodes``, task key ``upside_down_phase``):
without it the NLP sees only the start and target poses, which a flip and a jump share, so that a
solve can end at a jump (the back-flip on a fine grid: docs/verification.md). Block: dense (1, nx)
against the node's base coordinates, d R_zz / d(local rotation) = (-R_zy, R_zx, 0) through the
representation's tangent map.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, no_rows


def _bottom_row(quaternions: np.ndarray) -> np.ndarray:
    """(n, 3) the last row of each rotation matrix of unit quaternions (n, 4) in x, y, z, w order."""
    x, y, z, w = quaternions.T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


class UpsideDown(Constraint):
    name = "upside_down"
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        nodes = np.asarray(layout.problem.upside_down_nodes, dtype=int)
        return Rows(nodes, 1, -np.inf, 0.0) if nodes.size else no_rows(1)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.nodes = np.asarray(layout.problem.upside_down_nodes, dtype=int)
        self.block = pattern.add(rows, layout.base_idx[self.nodes])
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.row] = _bottom_row(ws.q[self.nodes, 3:7])[:, 2]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        bottom = _bottom_row(ws.q[self.nodes, 3:7])
        gradient = np.zeros((len(self.nodes), 1, 6))
        gradient[:, 0, 3], gradient[:, 0, 4] = -bottom[:, 1], bottom[:, 0]
        self.block.write(data, gradient @ ws.tangent[self.nodes])
