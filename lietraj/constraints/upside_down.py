"""Attitude rows: the world component a . (R a) of the base's axis along a world axis a, bounded at chosen
nodes (one row each). Block: dense (1, nx) against the node's base coordinates: under R -> R exp(delta),
d(a . R a) = delta . (a x R^T a), through the representation's tangent map.

* ``upside_down``: R_zz <= 0 (a = z) at ``Problem.upside_down_nodes`` (task key ``upside_down_phase``): the
  row that makes a flip a flip. Without it the NLP sees only the start and target poses, which a flip and
  a jump share, so that a solve can end at a jump (the back-flip on a fine grid: docs/verification.md).
* ``flip_plane``: a . R a >= cos(tilt) at every node, a the flip axis (``Problem.flip_plane``, task key
  ``flip_tilt``): the base's axis along the flip axis stays within ``tilt`` of it, so that the turn stays
  about that axis (a pitch flip, not a twisting one).
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..representations.lie import quat_matrix
from ..workspace import Workspace
from .base import Constraint, no_rows


class AttitudeRow(Constraint):
    """a . R a at ``nodes(layout)`` within ``bounds(layout)``, a = ``axis(layout)`` (unit, world)."""

    section = "integration"

    @classmethod
    def nodes(cls, layout: Layout) -> np.ndarray:
        raise NotImplementedError

    @classmethod
    def axis(cls, layout: Layout) -> np.ndarray:
        raise NotImplementedError

    @classmethod
    def bounds(cls, layout: Layout) -> tuple[float, float]:
        raise NotImplementedError

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        nodes = cls.nodes(layout)
        return Rows(nodes, 1, *cls.bounds(layout)) if nodes.size else no_rows(1)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.node_list, self.world_axis = self.nodes(layout), self.axis(layout)
        self.block = pattern.add(rows, layout.base_idx[self.node_list])
        self.row = np.ascontiguousarray(rows[:, 0])

    def _body_view(self, ws: Workspace) -> np.ndarray:
        """(n, 3) R^T a: the world axis in each node's base frame."""
        return np.einsum("nji,j->ni", quat_matrix(ws.q[self.node_list, 3:7]), self.world_axis)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.row] = self._body_view(ws) @ self.world_axis

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        gradient = np.zeros((len(self.node_list), 1, 6))
        gradient[:, 0, 3:] = np.cross(self.world_axis, self._body_view(ws))
        self.block.write(data, gradient @ ws.tangent[self.node_list])


class UpsideDown(AttitudeRow):
    """z . R_k z = (R_k)_zz <= 0 at each of ``Problem.upside_down_nodes`` (1 row each): the base's up axis
    below the horizon there, which makes a flip a flip."""

    name = "upside_down"

    @classmethod
    def nodes(cls, layout: Layout) -> np.ndarray:
        return np.asarray(layout.problem.upside_down_nodes, dtype=int)

    @classmethod
    def axis(cls, layout: Layout) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0])

    @classmethod
    def bounds(cls, layout: Layout) -> tuple[float, float]:
        return -np.inf, 0.0


class FlipPlane(AttitudeRow):
    """a . R_k a >= cos(tilt) at every node k = 0 .. N (1 row each), (a, tilt) ``Problem.flip_plane``:
    the turn stays about the flip axis a."""

    name = "flip_plane"

    @classmethod
    def nodes(cls, layout: Layout) -> np.ndarray:
        return np.arange(layout.n_nodes) if layout.problem.flip_plane is not None else np.zeros(0, dtype=int)

    @classmethod
    def axis(cls, layout: Layout) -> np.ndarray:
        plane = layout.problem.flip_plane
        return np.zeros(3) if plane is None else np.asarray(plane[0], dtype=float)

    @classmethod
    def bounds(cls, layout: Layout) -> tuple[float, float]:
        plane = layout.problem.flip_plane
        return (-np.inf if plane is None else float(np.cos(plane[1]))), np.inf
