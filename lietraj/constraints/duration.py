"""Total duration: the phases' durations sum to within the problem's ``total_duration`` (1 row, with the
target's; only where a phase's duration is a decision: else the sum is fixed and checked when the
problem is built)."""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, no_rows


class TotalDuration(Constraint):
    name = "total_duration"
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        bounds = layout.problem.total_duration
        if bounds is None or not len(layout.duration_idx):
            return no_rows(1)
        return Rows(np.array([layout.n_nodes - 1]), 1, bounds[0], bounds[1], place="end")

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        problem = layout.problem
        fixed = np.ones(len(problem.steps), dtype=bool)
        for free in problem.free_durations:
            fixed[free.first : free.first + free.count] = False
        self.fixed = float(problem.steps[fixed].sum())
        count = len(layout.duration_idx)
        pattern.add(rows, layout.duration_idx[None, :], value=np.ones((1, count)))

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows[0]] = self.fixed + z[self.layout.duration_idx].sum()
