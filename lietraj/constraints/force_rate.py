"""Force rate: a point in contact at k and k + 1 changes its force by at most D per component,
-D <= f_{k+1} - f_k <= D (3 rows; only if the problem bounds the rate: D is interval k's
``Problem.force_rate_bounds``).

Where a point leaves contact its last force is bounded by +-D instead (variable bounds).
"""

from __future__ import annotations

import numpy as np

from ..layout import Layout, Rows
from .base import LinearDifference, no_rows, stay_rows


class ForceRate(LinearDifference):
    name = "force_rate"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        bounds = layout.problem.force_rate_bounds
        if bounds is None:
            return no_rows(3)
        rate = bounds[layout.pair_node[layout.stay_from], None]
        return stay_rows(layout, 3, -rate, rate)

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, None | np.ndarray]:
        return layout.force_cols[layout.stay_to], layout.force_cols[layout.stay_from], None
