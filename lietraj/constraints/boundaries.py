"""Boundaries: the base pose at the first and last node equals the start and target poses.

Rows ``start`` (first in the constraint vector) and ``target`` (last), ndiff
each: x_k (-) x_target in the representation's difference. Blocks: dense
(ndiff, nx) against the node's base coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint


class Boundaries(Constraint):
    """x_k (-) x_pose = 0 at k = 0 (x_pose the start pose, rows ``start``) and k = N (the target pose,
    rows ``target``), ndiff rows each."""

    name = "boundaries"
    labels = ("start", "target")
    section = "integration"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        return Rows(np.array([0, layout.n_nodes - 1]), layout.rep.ndiff, 0.0, 0.0, place=("start", "end"), label=cls.labels)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        problem, rep = layout.problem, layout.rep
        self.nodes = np.array([0, layout.n_nodes - 1])
        # the start and target base poses, in the representation's coordinates, and their tangent maps
        self.poses = np.stack([rep.from_pose(pin.XYZQUATToSE3(q[:7])) for q in (problem.start_q, problem.target_q)])
        self.pose_tangents = rep.tangent_maps(self.poses)
        self.cols = layout.base_idx[self.nodes]
        self.block = pattern.add(rows, self.cols)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = self.layout.rep.difference_batch(self.poses, z[self.cols], False)[0]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        tangents = (self.pose_tangents, ws.tangent[self.nodes])
        self.block.write(data, self.layout.rep.difference_batch(self.poses, z[self.cols], tangents=tangents)[2])
