"""What an evaluation writes: Pinocchio Data, per-evaluation buffers, and the state kept between callbacks.

A :class:`Workspace` is made from a :class:`~lietraj.layout.Layout` (the
Model/Data split of Pinocchio and crocoddyl). It runs the Pinocchio passes
that every constraint kind reads, node by node into stacked arrays:

* :meth:`update` (the state at z): z's node arrays (``x``, ``s``, ``v``, ``a``,
  ``force``, gathered once), configurations, placements of the joints that
  carry points, every point's world position, the contact wrenches. It is
  kept for the next callback at the same z (Ipopt asks for the Jacobian where it
  last evaluated the constraints), so the forward kinematics runs once per state;
  ``kept`` holds what a kind's value pass leaves for its Jacobian at that state.
* :meth:`torques`: inverse dynamics with the contact wrenches into ``tau``.
* :meth:`derivatives`: the RNEA derivatives, a run of ``chunk`` nodes at a time
  handed to a writer while they are in the cache, and the world-frame joint
  Jacobians and torques they compute on the way (``world_jac``, Pinocchio's data.J; ``tau``); then
  :meth:`point_jacobians` from them; :meth:`tangents` the base tangent maps.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from .layout import Layout
from .phases import average_weights, node_steps
from .representations.lie import skew

#: Bytes of RNEA derivatives held between the Pinocchio loop and the Jacobian's data (3 nv x nv per node).
CHUNK_BYTES = 1 << 20


class Workspace:
    """Buffers of one transcription's evaluations (shapes in the comments; P points, ``pairs`` in contact)."""

    def __init__(self, layout: Layout):
        self.layout = lay = layout
        model, n, nv, P, pairs = lay.model, lay.n_nodes, lay.nv, len(lay.points), len(lay.pair_node)
        self.model = model
        self.data_kin = model.createData()
        self.data_dyn = model.createData()
        self.q = np.zeros((n, model.nq))  # (N+1, nq) configurations
        self.tangent = np.zeros((n, 6, lay.nx))  # base tangent maps at the Jacobian's point
        self.pair_jac = np.zeros((pairs, 3, nv))  # world-frame linear Jacobians of the points in contact
        self.height_jac = np.zeros((n, P, nv))  # height rows of every point's Jacobian (the free points' are read)
        self.pair_lever_t = np.zeros((pairs, 3, 6))  # [I, -[p]x]: a pair's point Jacobian from its joint's
        self.pair_lever_t[:, :, :3] = np.eye(3)
        self.height_lever = np.ones((n, P, 3))  # [1, -x, y]: a point's height row from J_vz, J_wy, J_wx
        self.point_pos = np.zeros((n, P, 3))  # world positions of the points
        self.pair_pos = np.zeros((pairs, 3))  # world positions of the points in contact
        self.joint_placement = np.zeros((n, len(lay.point_joints), 4, 4))  # world_M_joint of the point joints
        self.joint_rot = self.joint_placement[:, :, :3, :3]  # views: rotations and positions
        self.joint_pos = self.joint_placement[:, :, :3, 3]
        self.world_jac = np.zeros((n, 6, nv))  # Pinocchio's data.J: every joint's axis in the world frame
        self.chunk = min(n, max(1, CHUNK_BYTES // (3 * nv * nv * 8)))
        self.dtau_dq = np.zeros((self.chunk, nv, nv))  # the RNEA derivatives of a run of nodes
        self.dtau_dv = np.zeros((self.chunk, nv, nv))
        self.mass = np.zeros((self.chunk, nv, nv))
        self.average = lay.problem.formulation.dynamics == "average"  # two RNEA passes per node but the last (DYNAMICS_FORMS)
        self.dtau_dv_next = np.zeros((self.chunk, nv, nv)) if self.average else None  # d tau_k / d v_{k+1}
        self.free = bool(len(lay.step_idx))  # steps that are decisions: set at each state (configure)
        self._set_steps(lay.problem.steps)
        self.pass_change = np.zeros((n, nv)) if self.average and self.free else None  # RNEA(v_{k+1}) - RNEA(v_k)
        self.tau = np.zeros((n, nv))
        self.wrenches = np.zeros((n, len(lay.force_slots), 6))  # joint-local contact wrenches of the force joints
        self.fext = pin.StdVec_Force()
        self.fext.extend([pin.Force.Zero() for _ in range(model.njoints)])
        self.fext_holds_last_node = True  # all zero: as after a pass whose last node carries no force
        self.state_z: np.ndarray | None = None  # the decision vector the state belongs to
        self.kept: dict[str, Any] = {}  # what kinds' value passes keep for their Jacobians at that state

    def holds(self, z: np.ndarray) -> bool:
        """Whether the state is that of z."""
        return self.state_z is not None and np.array_equal(z, self.state_z)

    def configure(self, z: np.ndarray) -> None:
        """z's node arrays: base ``x`` (N+1, nx), joints ``s`` (N+1, nj), ``v`` and ``a`` (N+1, nv), contact
        forces ``force`` (pairs, 3); and the (N+1, nq) Pinocchio configurations ``q``. The state is
        incomplete until :meth:`kinematics`."""
        self.state_z = None
        self.kept.clear()
        lay = self.layout
        self.x, self.s = z[lay.base_idx], z[lay.joint_idx]
        self.v, self.a = z[lay.vel_idx], z[lay.acc_idx]
        self.force = z[lay.force_cols]
        if self.free:
            self._set_steps(lay.problem.steps_at(z[lay.step_idx]))
        self.q[:, :7] = lay.rep.configs(self.x)
        self.q[:, 7:] = self.s

    def _set_steps(self, steps: np.ndarray) -> None:
        """The intervals' ``steps`` (N,), the nodes' ``node_steps`` (N+1,) and the average dynamics'
        ``next_weight`` (N,) (:func:`~lietraj.problem.average_weights`)."""
        self.steps, self.node_steps, self.next_weight = steps, node_steps(steps), average_weights(steps)

    def kinematics(self, z: np.ndarray) -> None:
        """Node by node, forward kinematics and the placements of the point joints; then for all nodes
        at once every point's world position p = R r + t, and the contact wrenches. Completes the state of z."""
        lay, data, joints = self.layout, self.data_kin, self.layout.point_joints
        for k in range(lay.n_nodes):
            pin.forwardKinematics(self.model, data, self.q[k])
            placements = data.oMi.tolist()  # references into data, read at once: faster than indexing oMi
            self.joint_placement[k] = [placements[joint].homogeneous for joint in joints]
        rotation = self.joint_rot[:, lay.point_slot]
        self.point_pos[:] = np.einsum("kpij,pj->kpi", rotation, lay.frame_offset) + self.joint_pos[:, lay.point_slot]
        self.pair_pos = self.point_pos[lay.pair_node, lay.pair_point]  # (pairs, 3): the points in contact
        self._joint_forces(z)
        self.state_z = z.copy()

    def update(self, z: np.ndarray) -> None:
        """The state of z (:meth:`configure` then :meth:`kinematics`), unless it is held already."""
        if not self.holds(z):
            self.configure(z)
            self.kinematics(z)

    def _joint_forces(self, z: np.ndarray) -> None:
        """Contact forces as Pinocchio joint-local wrenches on the joints that carry them, into
        ``wrenches`` (N+1, len(force_slots), 6); the entries of unloaded joints stay zero."""
        lay = self.layout
        if len(lay.pair_node):
            rotation = self.joint_rot[lay.pair_node, lay.pair_slot]
            local_force = np.einsum("pji,pj->pi", rotation, self.force)
            wrench = np.einsum("pij,pj->pi", lay.pair_lever, local_force)[lay.wrench_order]
            self.wrenches[lay.wrench_node, lay.wrench_slot] = np.add.reduceat(wrench, lay.wrench_starts)

    def tangents(self, z: np.ndarray) -> None:
        """The (N+1, 6, nx) base tangent maps at z, as ``tangent``."""
        self.tangent = self.layout.rep.tangent_maps(z[self.layout.base_idx])

    def torques(self, z: np.ndarray) -> None:
        """Inverse dynamics with the contact wrenches at every node into ``tau`` (N+1, nv), in the problem's
        form of the node dynamics (:data:`lietraj.problem.DYNAMICS_FORMS`); needs the state of z."""
        self._rnea_pass(z, None)

    def derivatives(self, z: np.ndarray, write_chunk: Callable[[int, int], None]) -> None:
        """The RNEA derivatives at every node, each run of ``chunk`` nodes handed to ``write_chunk(first,
        count)`` from ``dtau_dq``, ``dtau_dv``, ``mass`` (large horizons' would not fit in the cache), and
        the joint Jacobians ``world_jac`` (the same as computeJointJacobians') and the torques ``tau``; needs
        the state of z.
        Under the average dynamics each node's are the weighted mean of its two passes' (v_k and v_{k+1};
        :func:`~lietraj.problem.average_weights`), with
        d tau_k / d v_{k+1} in ``dtau_dv_next`` (and, where the steps are decisions, the two passes'
        difference in ``pass_change``: what a weight's change moves)."""
        self._rnea_pass(z, write_chunk)

    def _rnea_pass(self, z: np.ndarray, write_chunk: Callable[[int, int], None] | None) -> None:
        lay, model, data, fext, wrenches = self.layout, self.model, self.data_dyn, self.fext, self.wrenches
        forces = [fext[joint] for _, joint in lay.force_slots]  # references into fext
        q, v, a = self.q, self.v, self.a
        if not self.fext_holds_last_node:  # a pass stopped midway: clear every wrench, then set node 0's
            for force in forces:
                force.setZero()
        self.fext_holds_last_node = False
        for k, updates in enumerate(lay.wrench_updates):  # the node before node 0 is the last one
            for i in updates:
                forces[i].vector = wrenches[k, i]
            pair = self.average and k < lay.n_nodes - 1
            if pair:
                later = self.next_weight[k]
                earlier = 1.0 - later
            if write_chunk is None:
                self.tau[k] = pin.rnea(model, data, q[k], v[k], a[k], fext)
                if pair:
                    self.tau[k] = earlier * self.tau[k] + later * pin.rnea(model, data, q[k], v[k + 1], a[k], fext)
                continue
            i = k % self.chunk
            self.dtau_dq[i], self.dtau_dv[i], self.mass[i] = pin.computeRNEADerivatives(model, data, q[k], v[k], a[k], fext)
            self.tau[k] = data.tau
            if pair:
                dq, dv, _ = pin.computeRNEADerivatives(model, data, q[k], v[k + 1], a[k], fext)
                if self.pass_change is not None:
                    self.pass_change[k] = data.tau - self.tau[k]
                self.tau[k] = earlier * self.tau[k] + later * data.tau
                self.dtau_dq[i] = earlier * self.dtau_dq[i] + later * dq
                self.dtau_dv[i] *= earlier
                self.dtau_dv_next[i] = later * dv
            self.world_jac[k] = data.J
            if i == self.chunk - 1 or k == lay.n_nodes - 1:
                write_chunk(k - i, i + 1)
        self.fext_holds_last_node = True

    def point_jacobians(self) -> None:
        """From ``world_jac`` (after :meth:`derivatives`), as batched products: the linear Jacobians
        [I, -[p]x] J of the points in contact (``pair_jac``), and the height rows J_vz - x J_wy + y J_wx
        of every point on the (node, point) grid (``height_jac``). Valid over each point's support: the
        blocks read no other column."""
        lay, jac = self.layout, self.world_jac
        if len(lay.pair_node):
            self.pair_lever_t[:, :, 3:] = -skew(self.pair_pos)
            np.matmul(self.pair_lever_t, jac[lay.pair_node], out=self.pair_jac)
        if len(lay.free_node):
            self.height_lever[:, :, 1] = -self.point_pos[:, :, 0]
            self.height_lever[:, :, 2] = self.point_pos[:, :, 1]
            np.matmul(self.height_lever, jac[:, [2, 4, 3]], out=self.height_jac)
