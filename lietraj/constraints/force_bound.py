"""Force bound: each contact force's norm within the problem's limit F (1.5 m g), one row per pair.

In the problem's form (:data:`lietraj.problem.FORCE_BOUND_FORMS`): ``norm``
sqrt(|f|^2 + eps^2) <= sqrt(F^2 + eps^2), ``scaled`` |f|^2 / F <= F,
``squared`` |f|^2 <= F^2. Block: dense (1, 3) against the force, its gradient.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..problem import FORCE_NORM_SMOOTHING
from ..workspace import Workspace
from .base import Constraint, pair_rows


class ForceBound(Constraint):
    """g(f) <= g(F) per pair (1 row), F = 1.5 m g, g the problem's form: sqrt(|f|^2 + eps^2) (``norm``),
    |f|^2 / F (``scaled``), |f|^2 (``squared``)."""

    name = "force_norm"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        problem = layout.problem
        limit = problem.force_limit
        upper = {"norm": np.hypot(limit, FORCE_NORM_SMOOTHING), "scaled": limit, "squared": limit**2}[problem.formulation.force_bound]
        return pair_rows(layout, 1, -np.inf, upper)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.form, self.limit = layout.problem.formulation.force_bound, layout.problem.force_limit
        self.block = pattern.add(rows, layout.force_cols)
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.row] = self.bound(ws.force)[0]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        self.block.write(data, self.bound(ws.force)[1][:, None, :])

    def bound(self, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rows of the (pairs, 3) forces in the problem's form, and their gradients (pairs, 3)."""
        squared = np.einsum("pi,pi->p", force, force)
        if self.form == "squared":
            return squared, 2.0 * force
        if self.form == "scaled":
            return squared / self.limit, (2.0 / self.limit) * force
        norm = np.sqrt(squared + FORCE_NORM_SMOOTHING**2)
        return norm, force / norm[:, None]
