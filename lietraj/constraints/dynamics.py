"""Dynamics: inverse dynamics with the contact forces, RNEA(q, v, a, f) = (0_6, tau), per node (nv rows).

The six base rows are 0, the joint torques within the effort limits. Blocks
per node: base coordinates (dense (nv, nx), RNEA's dq chained by the tangent
map), joints, velocities and accelerations (the kinematic tree's pattern:
``computeRNEADerivatives``), and per contact pair its force's columns (over
its joint's support: -J^T). Pinocchio's derivatives hold each contact wrench
fixed in its joint's frame; :meth:`Dynamics.rotation_term` adds what turning
it with the joint contributes. With the problem's ``dynamics`` = average
(:data:`lietraj.problem.DYNAMICS_FORMS`) node k's rows also get a block on v_{k+1}, and, where a free
step (a phase whose duration is a decision) changes the weights of its two passes, a column on it.
"""

from __future__ import annotations

import numpy as np

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..phases import average_weight_sensitivity
from ..representations.lie import skew
from ..workspace import Workspace
from .base import Constraint, StepColumns, per_joint_gather


class Dynamics(Constraint):
    """tau_k = M(q_k) a_k + b(q_k, .) - J(q_k)^T f_k per node k = 0 .. N (nv rows, b in the problem's
    ``dynamics`` form): base rows 0, joint rows within +-limit_share * effortLimit."""

    name = "dynamics"
    section = "dynamics"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        effort = layout.model.effortLimit[6:] * layout.problem.limit_share
        low, high = np.concatenate([np.zeros(6), -effort]), np.concatenate([np.zeros(6), effort])
        return Rows(np.arange(layout.n_nodes), layout.nv, low, high)

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        lay, tree, nv = layout, layout.tree, layout.nv
        self.base = pattern.add(rows, lay.base_idx)
        self.joint = pattern.add(rows, lay.joint_idx, tree[:, 6:])
        self.vel = pattern.add(rows, lay.vel_idx, tree)
        self.acc = pattern.add(rows, lay.acc_idx, tree)
        self.force = per_joint_gather(pattern, lay, lay.pair_slot, rows[lay.pair_node], lay.force_cols,
                                      lambda support: np.repeat(support[:, None], 3, axis=1), (3, nv), transposed=True)
        self.average = lay.problem.formulation.dynamics == "average"
        if self.average:
            self.vel_next = pattern.add(rows[:-1], lay.vel_idx[1:], tree)
        # the average's weights move with the free steps of a node's two intervals
        sensitivity = lay.problem.step_sensitivity
        edges = np.zeros((lay.n_nodes, sensitivity.shape[1]), dtype=bool)
        edges[1:-1] = sensitivity[1:] != sensitivity[:-1]
        self.durations = StepColumns(pattern, lay, rows, edges & self.average)
        self.loaded_base = self.base.entries(lay.loaded_nodes)
        self.loaded_joint = self.joint.entries(lay.loaded_nodes)
        self.force_support = lay.slot_support[lay.force_slot_index].astype(float)  # (force joints, nv)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = ws.tau

    def jacobian_chunk(self, ws: Workspace, data: np.ndarray, first: int, count: int) -> None:
        """The RNEA derivatives of nodes first .. first + count, from the workspace's chunk buffers."""
        dq = ws.dtau_dq[:count]
        self.base.write(data, dq[:, :, :6] @ ws.tangent[first : first + count], first)
        self.joint.write(data, dq[:, :, 6:], first)
        self.vel.write(data, ws.dtau_dv[:count], first)
        if self.average and first < self.layout.n_nodes - 1:
            self.vel_next.write(data, ws.dtau_dv_next[: min(count, self.layout.n_nodes - 1 - first)], first)
        self.acc.write(data, ws.mass[:count], first)  # computeRNEADerivatives fills all of M (pin 4.1)

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        if self.durations.block is not None:  # tau_k moves with its weight w_k by RNEA(v_{k+1}) - RNEA(v_k)
            weights = average_weight_sensitivity(ws.steps, self.layout.problem.step_sensitivity)
            self.durations.write(data, ws.pass_change, np.vstack([weights, np.zeros((1, weights.shape[1]))]))
        if not len(self.layout.pair_node):
            return
        term = self.rotation_term(ws, z)
        self.base.subtract(data, term[:, :, :6] @ ws.tangent[self.layout.loaded_nodes], self.loaded_base)
        self.joint.subtract(data, term[:, :, 6:], self.loaded_joint)
        self.force.write(data, ws.pair_jac, negate=True)

    def rotation_term(self, ws: Workspace, z: np.ndarray) -> np.ndarray:
        """(nodes with contacts, nv, nv): d(J^T f)/dq that Pinocchio leaves out. It holds each contact force fixed in its
        joint's frame; a world-frame force f at world point p turns in that frame under q (+) dq. Over
        the joint's support, with J Pinocchio's world-frame joint Jacobian (data.J), the term is
        J^T [[f]x; [p]x [f]x] J_ang, summed over the joint's points in contact."""
        lay = self.layout
        force = ws.force[lay.wrench_order]
        point = ws.pair_pos[lay.wrench_order]
        coupling = np.empty((len(force), 6, 3))
        coupling[:, :3] = skew(force)
        coupling[:, 3:] = force[:, :, None] * point[:, None, :]  # [p]x [f]x = f p^T - (p . f) I
        coupling[:, [3, 4, 5], [0, 1, 2]] -= np.einsum("pi,pi->p", point, force)[:, None]
        nodes = lay.loaded_nodes
        n, joints, nv = len(nodes), len(lay.force_slots), lay.nv
        summed = np.zeros((n, joints, 6, 3))
        summed[lay.wrench_loaded_node, lay.wrench_slot] = np.add.reduceat(coupling, lay.wrench_starts)
        jac = ws.world_jac[nodes, None] * self.force_support[None, :, None, :]  # (n, joints, 6, nv)
        turned = summed @ jac[:, :, 3:]
        return jac.reshape(n, joints * 6, nv).transpose(0, 2, 1) @ turned.reshape(n, joints * 6, nv)
