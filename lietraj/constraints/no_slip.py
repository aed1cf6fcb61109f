"""No slip: a point in contact at k and k + 1 keeps its horizontal position.

* ``no_slip``: c_{k+1, xy} - c_{k, xy} = 0 (2 rows), for every such point, or under
  ``contact_rows = independent`` for one point of a rigid group (:meth:`~lietraj.layout.Layout._contact_roles`);
* ``no_turn``: d . (c_{k+1, xy} - c_{k, xy}) = 0 (1 row) for a second point of the group, d the
  horizontal normal to the line between the two: with the first point held, the group cannot
  turn about it. Constant blocks +-d.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, LinearDifference, stay_rows


class NoSlip(LinearDifference):
    """c_{k+1, xy} - c_{k, xy} = 0 per point in contact at k and k + 1 (2 rows; under
    ``contact_rows = independent`` one point per rigid group)."""

    name = "no_slip"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return stay_rows(layout, 2, 0.0, 0.0, layout.slip_stays)

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        stays = layout.slip_stays
        return layout.pos_cols[layout.stay_to[stays], :2], layout.pos_cols[layout.stay_from[stays], :2], ()


class NoTurn(Constraint):
    """d . (c_{k+1, xy} - c_{k, xy}) = 0 per second point of a rigid group in contact at k and k + 1
    (1 row), d the unit horizontal normal to the line from the group's first point at the start pose."""

    name = "no_turn"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return stay_rows(layout, 1, 0.0, 0.0, layout.turn_stays)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        stays, direction = layout.turn_stays, layout.turn_direction[:, None, :]
        self.later = layout.pos_cols[layout.stay_to[stays], :2]
        self.earlier = layout.pos_cols[layout.stay_from[stays], :2]
        mask = np.ones((1, 2), dtype=bool)
        pattern.add(rows, self.later, mask, direction)
        pattern.add(rows, self.earlier, mask, -direction)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = np.sum(self.layout.turn_direction * (z[self.later] - z[self.earlier]), axis=1, keepdims=True)
