"""Terrain rows: contact on the surface, its friction pyramid, and clearance above it (terrain that is not flat).

On flat ground the contact height is a variable bound (c_z = 0), the pyramid
is constant (:mod:`.friction`) and the clearance is FK_z >= d (:mod:`.clearance`);
with a :class:`~lietraj.terrain.Terrain` of blocks or a height map h(x, y)
those have no rows and these kinds take their place:

* ``surface``: a point in contact lies on the surface, c_z - h(c_x, c_y) = 0
  (1 row per pair; dense (1, 3) block against c);
* ``surface_level``: a point in contact stands off every block's edge band,
  sum_b s_b (1 - s_b) <= :data:`EDGE_BAND_LIMIT` at (c_x, c_y), s_b the blocks' indicators
  (:meth:`~lietraj.terrain.Terrain.edge_bands`; 1 row per pair, terrain with blocks; a (1, 2) block against c_x, c_y);
* ``surface_friction``: the pyramid in the surface's frame [n, t1, t2]
  (:func:`~lietraj.terrain.surface_frame`), (mu n +- t1) . f >= 0 and
  (mu n +- t2) . f >= 0 with mu = mu(c_x, c_y) (4 rows per pair; blocks against
  f, dense, and against c_x, c_y, through h's second derivatives and mu's gradient);
* ``surface_clearance``: a free point stays above the surface,
  FK_z - h(FK_x, FK_y) >= d (d as in :mod:`.clearance`; 1 row per free point; its Jacobian is
  (-h_x, -h_y, 1) . J_lin = [w, p x w] . J over the point's joint support, with
  w = (-h_x, -h_y, 1) and J Pinocchio's world-frame joint Jacobian).
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..terrain import surface_frame
from ..workspace import Workspace
from .base import Constraint, directional_rows, no_rows, pair_rows, per_joint_gather
from .clearance import clearance_rows

#: The most of an edge band a point in contact may stand on (``surface_level``): each block's indicator within
#: about 1 % of 0 or 1, so the point lies within a tenth of the band's width (4 mm of the default 4 cm) of its
#: outer ends, on level ground, and the plan's height there is within 1 % of the block's height of the simulator's
#: sharp box. Without it g1-stairs stood its toes on the blend over a riser, 7 cm up, where MuJoCo's step has a
#: vertical face (docs/simulation.md, "Contacts off the blocks' edges").
EDGE_BAND_LIMIT = 0.01

#: The pyramid's faces: (sign of the tangent term, which tangent: 1 = t1, 2 = t2); flat: the order of :mod:`.friction`.
FACES = ((1.0, 1), (-1.0, 1), (1.0, 2), (-1.0, 2))


class Surface(Constraint):
    """c_z - h(c_x, c_y) = 0 per pair (1 row; terrain not flat): the contact point lies on the surface."""

    name = "surface"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        if layout.problem.terrain.flat:
            return no_rows(1)
        return pair_rows(layout, 1, 0.0, 0.0)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.terrain = layout.problem.terrain
        self.block = pattern.add(rows, layout.pos_cols)
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        c = z[self.layout.pos_cols]
        out[self.row] = c[:, 2] - self.terrain.height(c[:, :2])[0]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        gradient = self.terrain.height(z[self.layout.pos_cols[:, :2]])[1]
        self.block.write(data, np.concatenate([-gradient, np.ones((len(gradient), 1))], axis=1)[:, None, :])


class SurfaceLevel(Constraint):
    """sum_b s_b (1 - s_b) <= EDGE_BAND_LIMIT at each pair's contact position (1 row; terrain with blocks): a point in
    contact stands on a block's top or on the ground beside it, not where the height blends over an edge."""

    name = "surface_level"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        if not layout.problem.terrain.blocks:
            return no_rows(1)
        return pair_rows(layout, 1, -np.inf, EDGE_BAND_LIMIT)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.terrain = layout.problem.terrain
        self.block = pattern.add(rows, layout.pos_cols[:, :2])
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.row] = self.terrain.edge_bands(z[self.layout.pos_cols[:, :2]])[0]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        self.block.write(data, self.terrain.edge_bands(z[self.layout.pos_cols[:, :2]])[1][:, None, :])


class SurfaceFriction(Constraint):
    """(mu n +- t1) . f >= 0 and (mu n +- t2) . f >= 0 per pair (4 rows; terrain not flat), [n, t1, t2]
    the surface frame and mu = mu(c_x, c_y) at the contact, times the problem's ``friction_scale`` (1/sqrt(2) under
    ``friction_cone = "inscribed"``, times ``friction_share``)."""

    name = "surface_friction"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        if layout.problem.terrain.flat:
            return no_rows(4)
        return pair_rows(layout, 4, 0.0, np.inf)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.terrain = layout.problem.terrain
        self.force = pattern.add(rows, layout.force_cols)
        self.position = pattern.add(rows, layout.pos_cols[:, :2])
        self.signs = np.array([sign for sign, _ in FACES])
        self.scale = layout.problem.friction_scale
        self.tangent = np.array([which for _, which in FACES])

    def faces(self, xy: np.ndarray) -> tuple[np.ndarray, ...]:
        """At contact positions xy (pairs, 2): the faces A (pairs, 4, 3), their derivatives with respect to the
        height gradient (pairs, 2, 4, 3), the normals (pairs, 3), h's Hessian (pairs, 2, 2) and mu's gradient (pairs, 2)."""
        _, gradient, hessian = self.terrain.height(xy)
        mu, mu_gradient = self.terrain.friction_at(xy)
        mu, mu_gradient = self.scale * mu, self.scale * mu_gradient
        frame, d_frame = surface_frame(gradient)
        faces = mu[:, None, None] * frame[:, None, 0] + self.signs[:, None] * frame[:, self.tangent]
        d_faces = mu[:, None, None, None] * d_frame[:, :, None, 0] + self.signs[:, None] * d_frame[:, :, self.tangent]
        return faces, d_faces, frame[:, 0], hessian, mu_gradient

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        faces = self.faces(z[self.layout.pos_cols[:, :2]])[0]
        out[self.rows] = np.einsum("pij,pj->pi", faces, ws.force)

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        faces, d_faces, normal, hessian, mu_gradient = self.faces(z[self.layout.pos_cols[:, :2]])
        self.force.write(data, faces)
        by_gradient = np.einsum("paij,pj->pia", d_faces, ws.force)  # (pairs, 4, 2): d rows / d (h_x, h_y)
        by_position = by_gradient @ hessian + np.einsum("p,pj->pj", np.einsum("pi,pi->p", normal, ws.force), mu_gradient)[:, None, :]
        self.position.write(data, by_position)


class SurfaceClearance(Constraint):
    """FK_z - h(FK_x, FK_y) >= d_j per free (node k, point j) (1 row; terrain not flat), d_j and the
    ``on_ground`` upper bound TAKE_OFF_RISE as in :class:`~lietraj.constraints.clearance.Clearance`."""

    name = "surface_clearance"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return no_rows(1) if layout.problem.terrain.flat else clearance_rows(layout)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        lay = layout
        self.terrain = lay.problem.terrain
        self.joint = per_joint_gather(pattern, lay, lay.point_slot[lay.free_point], rows, lay.joint_idx[lay.free_node],
                                      lambda support: support[None, 6:], (1, lay.nv), (0, 6))
        self.base = pattern.add(rows, lay.base_idx[lay.free_node])
        self.row = np.ascontiguousarray(rows[:, 0])

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        lay = self.layout
        p = ws.point_pos[lay.free_node, lay.free_point]
        out[self.row] = p[:, 2] - self.terrain.height(p[:, :2])[0]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        lay = self.layout
        p = ws.point_pos[lay.free_node, lay.free_point]
        gradient = self.terrain.height(p[:, :2])[1]
        w = np.concatenate([-gradient, np.ones((len(p), 1))], axis=1)
        row = directional_rows(p, w[:, None, :], ws.world_jac[lay.free_node])
        self.base.write(data, row[:, :, :6] @ ws.tangent[lay.free_node])
        self.joint.write(data, row)
