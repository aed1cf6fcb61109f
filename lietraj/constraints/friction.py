"""Friction: each contact force in the friction pyramid, 4 rows per pair F f >= 0 (constant Jacobian F).

F's rows are the pyramid's faces (+-1, 0, mu) and (0, +-1, mu), mu the problem's times its
``friction_scale`` (1/sqrt(2) under ``friction_cone = "inscribed"``, times ``friction_share``). On flat ground
only; other terrain has the surface's pyramid instead (:mod:`lietraj.constraints.terrain`).
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, no_rows, pair_rows


class Friction(Constraint):
    """mu f_z +- f_x >= 0 and mu f_z +- f_y >= 0 per pair (4 rows, F f >= 0; flat ground): f within the
    friction pyramid."""

    name = "friction"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        if not layout.problem.terrain.flat:
            return no_rows(4)
        return pair_rows(layout, 4, 0.0, np.inf)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        mu = layout.problem.mu * layout.problem.friction_scale
        self.faces = np.array([[1, 0, mu], [-1, 0, mu], [0, 1, mu], [0, -1, mu]], dtype=float)
        pattern.add(rows, layout.force_cols, None, self.faces)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = ws.force @ self.faces.T
