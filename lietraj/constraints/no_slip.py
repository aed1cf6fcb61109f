"""No slip: a point in contact at k and k + 1 keeps its horizontal position.

* ``no_slip``: c_{k+1, xy} - c_{k, xy} = 0 (2 rows), for every such point, or under
  ``contact_rows = independent`` for one point of a rigid group (:meth:`~lietraj.layout.Layout._contact_roles`);
* ``no_turn``: d . (c_{k+1, xy} - c_{k, xy}) = 0 (1 row) for a second point of the group, d the
  horizontal normal to the line between the two: with the first point held, the group cannot
  turn about it. Constant blocks +-d;
* ``rest_slip``: FK_xy(q_f) - c_{k, xy} = 0 (2 rows) for a point in contact at k and not at its neighbour f:
  f = k + 1 under ``take_off = "at_rest"`` (it has not slid at its first node off the ground), f = k - 1 under
  ``touch_down = "at_rest"`` (it is already where it lands at its last node before it touches); its clearance
  row holds it on the ground there. Under ``touch_down = "slow"`` a touch-down's rows are bounded by +-TOUCH_DOWN_SPEED
  times the interval instead (:data:`~lietraj.formulation.TOUCH_DOWN_SPEED`). Blocks: the x and y rows of the point's world Jacobian at k + 1 over its joint's support (one
  gather per joint), the base coordinates (dense (2, nx)), and -I against c_{k, xy}.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..formulation import TOUCH_DOWN_SPEED
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, LinearDifference, add_diagonal, directional_rows, no_rows, per_joint_gather, stay_rows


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


class RestSlip(Constraint):
    """FK_xy(q_f, j) - c_{k, j, xy} = 0 per point j in contact at node k and not at its neighbour f (2 rows): f = k + 1
    under ``take_off = "at_rest"`` (the point leaves the ground where it last touched it), f = k - 1 under
    ``touch_down = "at_rest"`` (it is where it lands a node before it touches)."""

    name = "rest_slip"

    @staticmethod
    def rests(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """(pairs (k, j), the free points (f, j) on the (node, point) grid) of the rows, take-offs then touch-downs."""
        forms, active = layout.problem.formulation, layout.active
        events = []
        if forms.take_off == "at_rest":
            node, point = np.nonzero(active[:-1] & ~active[1:])
            events.append((node, node + 1, point))
        if forms.touch_down != "free":
            node, point = np.nonzero(~active[:-1] & active[1:])
            events.append((node + 1, node, point))
        contact, free, point = (np.concatenate(parts).astype(int) for parts in zip(*events)) if events else (np.zeros(0, int),) * 3
        pairs = np.array([layout.pair_of[(k, j)] for k, j in zip(contact, point)], dtype=int)
        return pairs, free * len(layout.points) + point

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        pairs, grid = cls.rests(layout)
        if not len(pairs):
            return no_rows(2)
        first = np.minimum(layout.pair_node[pairs], grid // len(layout.points))
        slack = np.zeros((len(pairs), 2))
        if layout.problem.formulation.touch_down == "slow":
            landing = first < layout.pair_node[pairs]
            slack[landing] = TOUCH_DOWN_SPEED * layout.problem.steps[first[landing], None]
        return Rows(first, 2, -slack, slack, point=layout.pair_point[pairs], place="interval_point")

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        lay = layout
        pairs, grid = self.rests(lay)
        self.node, self.point = np.divmod(grid, len(lay.points))
        self.contact = lay.pos_cols[pairs, :2]
        self.joint = per_joint_gather(pattern, lay, lay.point_slot[self.point], rows, lay.joint_idx[self.node],
                                      lambda support: np.tile(support[6:], (2, 1)), (2, lay.nv), (0, 6))
        self.base = pattern.add(rows, lay.base_idx[self.node])
        add_diagonal(pattern, rows, self.contact, -1.0)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = ws.point_pos[self.node, self.point, :2] - z[self.contact]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        horizontal = np.broadcast_to(np.eye(3)[:2], (len(self.node), 2, 3))
        rows = directional_rows(ws.point_pos[self.node, self.point], horizontal, ws.world_jac[self.node])
        self.base.write(data, rows[:, :, :6] @ ws.tangent[self.node])
        self.joint.write(data, rows)
