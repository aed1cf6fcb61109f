"""No slip: a point in contact at k and k + 1 keeps its horizontal position, c_{k+1, xy} - c_{k, xy} = 0 (2 rows)."""

from __future__ import annotations

import numpy as np

from ..layout import Layout, Rows
from .base import LinearDifference, stay_rows


class NoSlip(LinearDifference):
    name = "no_slip"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return stay_rows(layout, 2, 0.0, 0.0)

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, None | np.ndarray]:
        return layout.pos_cols[layout.stay_to, :2], layout.pos_cols[layout.stay_from, :2], None
