"""Contact kinematics: a point in contact is where its position variable says, FK(q) - c = 0 (3 rows per pair).

Blocks per pair: its joint's support columns of the point's world linear
Jacobian (one gather per joint), the base coordinates (dense (3, nx)), and
-I against the position variable c (constant).
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, add_diagonal, pair_rows, per_joint_gather


class Kinematics(Constraint):
    """FK_j(q_k) - c_{k,j} = 0 per pair (node k, point j in contact) (3 rows): the contact position
    variable is where the point is."""

    name = "kinematics"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return pair_rows(layout, 3, 0.0, 0.0)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        lay = layout
        self.joint = per_joint_gather(pattern, lay, lay.pair_slot, rows, lay.joint_idx[lay.pair_node],
                                      lambda support: np.tile(support[6:], (3, 1)), (3, lay.nv), (0, 6))
        self.base = pattern.add(rows, lay.base_idx[lay.pair_node])
        add_diagonal(pattern, rows, lay.pos_cols, -1.0)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = ws.pair_pos - z[self.layout.pos_cols]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        self.base.write(data, ws.pair_jac[:, :, :6] @ ws.tangent[self.layout.pair_node])
        self.joint.write(data, ws.pair_jac)
