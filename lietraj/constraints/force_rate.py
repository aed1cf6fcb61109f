"""Force rate: a point in contact at k and k + 1 changes its force by at most D per component,
-D <= f_{k+1} - f_k <= D (3 rows; only if the problem bounds the rate: D is interval k's
``Problem.force_rate_bounds``).

Where a point leaves contact its last force is bounded by +-D instead (variable bounds). Where interval
k's step is a decision (its phase's duration is), both are rows per second instead,
|f_{k+1} - f_k| / h_k <= R and |f_k| / h_k <= R, R = D / h_k: the bound per second is kept however
long the phase lasts.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, StepColumns, LinearDifference, no_rows, stay_rows


def free_intervals(layout: Layout) -> np.ndarray:
    """(N,) bool: the intervals whose step is a decision."""
    return np.any(layout.problem.step_sensitivity != 0, axis=1)


def fixed_stays(layout: Layout) -> np.ndarray:
    """The stays (indices into the layout's) whose interval has a fixed step."""
    return np.flatnonzero(~free_intervals(layout)[layout.pair_node[layout.stay_from]])


def leaving_pairs(layout: Layout) -> np.ndarray:
    """(pairs,) bool: a pair whose point is off the ground at the next node."""
    last = layout.n_nodes - 1
    return np.array([k < last and not layout.active[k + 1, j] for k, j in zip(layout.pair_node, layout.pair_point)], dtype=bool)


class ForceRate(LinearDifference):
    """-D_k <= f_{k+1} - f_k <= D_k per point in contact at k and k + 1 over a fixed-step interval k (3 rows),
    D_k = force_rate h_k / h (``Problem.force_rate_bounds``); free steps' rows: :class:`ForceRatePerSecond`."""

    name = "force_rate"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        bounds = layout.problem.force_rate_bounds
        if bounds is None:
            return no_rows(3)
        stays = fixed_stays(layout)
        rate = bounds[layout.pair_node[layout.stay_from[stays]], None]
        return stay_rows(layout, 3, -rate, rate, stays)

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        stays = fixed_stays(layout)
        return layout.force_cols[layout.stay_to[stays]], layout.force_cols[layout.stay_from[stays]], ()


class ForceRatePerSecond(Constraint):
    """The force-rate rows of the intervals whose step is a decision (see the module docstring): per
    instance, the pair at node k (``earlier``) and the same point's at k + 1 (``later``, -1 where it
    leaves contact), 3 rows (f_{k+1} - f_k) / h_k."""

    name = "force_rate_per_second"

    @classmethod
    def pairs(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """(earlier, later) pair indices of the instances, later -1 for a point leaving contact."""
        free = free_intervals(layout)
        stays = np.flatnonzero(free[layout.pair_node[layout.stay_from]])
        leaving = np.flatnonzero(leaving_pairs(layout) & free[np.minimum(layout.pair_node, len(free) - 1)])
        return (np.concatenate([layout.stay_from[stays], leaving]),
                np.concatenate([layout.stay_to[stays], np.full(len(leaving), -1)]))

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        problem = layout.problem
        if problem.force_rate is None:
            return no_rows(3)
        earlier, _ = cls.pairs(layout)
        rate = problem.force_rate / problem.h
        return Rows(layout.pair_node[earlier], 3, -rate, rate, point=layout.pair_point[earlier], place="interval_point")

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.earlier, self.later = self.pairs(layout)
        self.interval = layout.pair_node[self.earlier]
        self.staying = np.flatnonzero(self.later >= 0)
        self.later_block = None if not self.staying.size else pattern.add(
            rows[self.staying], layout.force_cols[self.later[self.staying]], np.eye(3, dtype=bool))
        self.earlier_block = pattern.add(rows, layout.force_cols[self.earlier], np.eye(3, dtype=bool))
        self.sensitivity = layout.problem.step_sensitivity[self.interval]
        self.durations = StepColumns(pattern, layout, rows, self.sensitivity != 0)

    def change(self, ws: Workspace) -> np.ndarray:
        """(instances, 3) f_{k+1} - f_k (f_{k+1} = 0 where the point leaves contact)."""
        change = -ws.force[self.earlier]
        change[self.staying] += ws.force[self.later[self.staying]]
        return change

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = self.change(ws) / ws.steps[self.interval, None]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        h = ws.steps[self.interval, None]
        inverse = np.broadcast_to(1.0 / h, (len(h), 3))  # the diagonals' entries
        if self.later_block is not None:
            self.later_block.write(data, inverse[self.staying])
        self.earlier_block.write(data, -inverse)
        self.durations.write(data, -self.change(ws) / h**2, self.sensitivity)
