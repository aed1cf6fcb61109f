"""The free phase durations' rows: each free phase's intervals have one step variable each, held equal
(:class:`EqualSteps`), and the phases' durations sum to within the problem's ``total_duration``
(:class:`TotalDuration`: 1 row, with the target's; only where a phase's duration is a decision: else
the sum is fixed and checked when the problem is built)."""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, LinearDifference, no_rows


class TotalDuration(Constraint):
    """T_lo <= sum_k h_k <= T_hi (1 row, with the target's), (T_lo, T_hi) the problem's ``total_duration``: the
    fixed steps' sum plus the free step variables; only where a phase's duration is a decision."""

    name = "total_duration"
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        bounds = layout.problem.total_duration
        if bounds is None or not len(layout.step_idx):
            return no_rows(1)
        return Rows(np.array([layout.n_nodes - 1]), 1, bounds[0], bounds[1], place="end")

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        problem = layout.problem
        fixed = np.ones(len(problem.steps), dtype=bool)
        for free in problem.free_durations:
            fixed[free.first : free.first + free.count] = False
        self.fixed = float(problem.steps[fixed].sum())
        count = len(layout.step_idx)
        pattern.add(rows, layout.step_idx[None, :], value=np.ones((1, count)))

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows[0]] = self.fixed + z[self.layout.step_idx].sum()


class EqualSteps(LinearDifference):
    """A free phase's intervals last the same: h_{k+1} - h_k = 0 between its consecutive intervals' step
    variables (1 row each, with interval k's rows). One variable per interval keeps each row reading
    its own interval's step only; a single duration column would touch every row of its phase and
    fill the KKT factorisation."""

    name = "equal_steps"
    section = "integration"

    @classmethod
    def pairs(cls, layout: Layout) -> np.ndarray:
        """(pairs,) indices j into the free intervals whose interval j + 1 follows it in the same phase."""
        problem = layout.problem
        phase = np.concatenate([np.full(f.count, i) for i, f in enumerate(problem.free_durations)]) if problem.free_durations else np.zeros(0)
        intervals = problem.free_intervals
        return np.flatnonzero((np.diff(intervals) == 1) & (np.diff(phase) == 0))

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        pairs = cls.pairs(layout)
        return Rows(layout.problem.free_intervals[pairs], 1, 0.0, 0.0, place="interval")

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        pairs = cls.pairs(layout)
        return layout.step_idx[pairs + 1][:, None], layout.step_idx[pairs][:, None], ()
