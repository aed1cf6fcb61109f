"""Clearance: a point not in contact stays above the ground, FK_z(q) >= d, one row per free (node, point).

The points are the robot's contact points where they are not in contact (d = 0), and
the problem's clearance points (e.g. every joint origin, d its link capsule's radius plus a margin:
:func:`~lietraj.links.clearance_heights`) at every node.
Under ``take_off = "on_ground"`` a contact point's row at its first node off the ground is also bounded
above, FK_z <= :data:`~lietraj.formulation.TAKE_OFF_RISE`: it leaves the ground at rest; under ``"at_rest"``
by 0 (it is still on the ground there); under ``touch_down = "at_rest"`` so is its row at its last node before
it touches. Blocks:
the height row of the point's Jacobian over its joint's support (one gather
per joint), and the base coordinates (dense (1, nx)). On flat ground only; other terrain has
FK_z - h(FK_x, FK_y) >= d instead (:mod:`lietraj.constraints.terrain`).
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..formulation import TAKE_OFF_RISE, TOUCH_DOWN_SPEED
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, no_rows, per_joint_gather


def clearance_rows(layout: Layout) -> Rows:
    """One row per free (node, point), height above the ground >= the point's own (0 for a contact point);
    under ``take_off = "on_ground"`` <= :data:`~lietraj.formulation.TAKE_OFF_RISE` at a point's first node off it,
    under ``"at_rest"`` <= 0 there; under ``touch_down = "at_rest"`` <= 0 at a point's last node before it touches
    (``"slow"``: <= TOUCH_DOWN_SPEED times the interval to it)."""
    node, point = layout.free_node, layout.free_point
    upper = np.full((len(node), 1), np.inf)
    forms = layout.problem.formulation
    rise = {"on_ground": TAKE_OFF_RISE, "at_rest": 0.0}.get(forms.take_off)
    if rise is not None:
        upper[(node > 0) & layout.active[np.maximum(node - 1, 0), point]] = rise
    if forms.touch_down != "free":
        last = layout.n_nodes - 1
        before = (node < last) & layout.active[np.minimum(node + 1, last), point]
        upper[before, 0] = 0.0 if forms.touch_down == "at_rest" else TOUCH_DOWN_SPEED * layout.problem.steps[node[before]]
    return Rows(node, 1, layout.problem.point_heights[point, None], upper, point=point, place="point")


class Clearance(Constraint):
    """FK_z(q_k, j) >= d_j per free (node k, point j) (1 row; flat ground), d_j 0 for a contact point; under
    ``take_off = "on_ground"`` also <= TAKE_OFF_RISE at a contact point's first node off the ground (``"at_rest"``: <= 0), and
    under ``touch_down = "at_rest"`` <= 0 at its last node before it touches."""

    name = "clearance"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return clearance_rows(layout) if layout.problem.terrain.flat else no_rows(1)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        lay = layout
        grid = lay.free_node * len(lay.points) + lay.free_point  # free points on the (node, point) grid
        self.joint = per_joint_gather(pattern, lay, lay.point_slot[lay.free_point], rows, lay.joint_idx[lay.free_node],
                                      lambda support: support[None, 6:], (1, lay.nv), (0, 6), items=grid)
        self.base = pattern.add(rows, lay.base_idx[lay.free_node])
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        lay = self.layout
        out[self.row] = ws.point_pos[lay.free_node, lay.free_point, 2]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        lay = self.layout
        self.base.write(data, ws.height_jac[lay.free_node, lay.free_point, None, :6] @ ws.tangent[lay.free_node])
        self.joint.write(data, ws.height_jac)
