"""The direct transcription of a :class:`~lietraj.problem.Problem`: variable and constraint layout,
bounds, the fixed Jacobian pattern, and the evaluation of constraints, cost and their derivatives.

Decision vector, node after node (k = 0..N)::

    [ x_k (nx: base, the representation's coordinates) | s_k (nj: joint positions)
      | v_k (nv) | a_k (nv) | per contact point in contact at k: f (3, world) , c (3, world) ]

Constraint vector (rows named in :attr:`Transcription.row_labels`)::

    start boundary (ndiff), then per node k:
      dynamics (nv: 6 base rows = 0, joint torques within effort limits)
      per contact point: kinematics FK(q) - c = 0 (3), friction pyramid (4, >= 0), force bound |f| <= 1.5 m g (1, in the problem's form)
      per free point (a contact point not in contact, or with body clearance a joint origin):
        clearance FK_z(q) >= 0 (1)
      if k < N: velocity integration (nv), configuration integration (ndiff + nj),
        per point in contact at k and k+1: no slip in x, y (2), force rate (3, if bounded)
    target boundary (ndiff) at the very end.

Every Pinocchio derivative is w.r.t. the local tangent q (+) dq; the base columns
are chained to the representation's coordinates by ``tangent_map``. An
evaluation runs Pinocchio node by node into stacked arrays, then does all the
small linear algebra for all nodes at once and writes each block kind into the
Jacobian's data array with one slice or gather (the RNEA derivatives a run of
nodes at a time, while they are in the cache). The Jacobian keeps the state of
the constraint evaluation at the same point (configurations, placements,
wrenches, the base integration's value pass), where Ipopt asks for it.
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .assembly import Block, Gather, SparsePattern
from .problem import FORCE_NORM_SMOOTHING, Problem
from .representations.base import IntegrationChain
from .representations.lie import skew

#: Bytes of RNEA derivatives held between the Pinocchio loop and the Jacobian's data (3 nv x nv per node).
CHUNK_BYTES = 1 << 20


@dataclass(frozen=True)
class RowLabel:
    """Rows ``start:stop`` of the constraint vector hold ``kind`` at ``node`` (for ``point``, if any)."""

    kind: str
    node: int
    point: str | None
    start: int
    stop: int


def tree_pattern(model: pin.Model) -> np.ndarray:
    """(nv, nv) bool: dofs i, j share a branch (one joint supports the other) — RNEA's derivative pattern."""
    joint_of_dof = np.empty(model.nv, dtype=int)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        joint_of_dof[joint.idx_v : joint.idx_v + joint.nv] = joint_id
    related = np.zeros((model.njoints, model.njoints), dtype=bool)
    for j in range(model.njoints):
        for ancestor in model.supports[j]:
            related[j, ancestor] = related[ancestor, j] = True
    return related[np.ix_(joint_of_dof, joint_of_dof)]


def support_dofs(model: pin.Model, joint_id: int) -> np.ndarray:
    """(nv,) bool: dofs of the joints that move ``joint_id`` (its support)."""
    mask = np.zeros(model.nv, dtype=bool)
    for j in model.supports[joint_id]:
        if j > 0:
            joint = model.joints[j]
            mask[joint.idx_v : joint.idx_v + joint.nv] = True
    return mask


class Transcription:
    """Layout, bounds, Jacobian pattern and evaluation of one problem.

    Index arrays: ``base_idx`` (N+1, nx), ``joint_idx`` (N+1, nj), ``vel_idx`` and
    ``acc_idx`` (N+1, nv); contact pairs (node, point) in contact, in layout order,
    with ``force_cols`` and ``pos_cols`` (pairs, 3); ``force_idx[k][j]`` and
    ``pos_idx[k][j]`` give the same per node and point.
    """

    def __init__(self, problem: Problem):
        self.problem = problem
        robot, rep = problem.robot, problem.representation
        self.model = model = robot.model
        self.rep = rep
        self.nx, self.nv = rep.nx, model.nv
        self.nj = model.nv - 6
        self.n_nodes = problem.n_nodes
        self.points = problem.points
        self.n_contact_points = len(robot.contact_points)
        self.frame_ids = [robot.frame_id(p) for p in self.points]
        self.frame_joint = np.array([model.frames[f].parentJoint for f in self.frame_ids])
        self.frame_offset = np.array([model.frames[f].placement.translation for f in self.frame_ids])
        self.active = problem.in_contact()
        mu = problem.mu  # the friction pyramid's four faces: rows @ f >= 0
        self.friction = np.array([[1, 0, mu], [-1, 0, mu], [0, 1, mu], [0, -1, mu]], dtype=float)
        limit, self.force_bound_form = problem.force_limit, problem.force_bound
        self.force_bound_upper = {"norm": np.hypot(limit, FORCE_NORM_SMOOTHING), "scaled": limit, "squared": limit**2}[problem.force_bound]
        self.data_kin = model.createData()
        self.data_dyn = model.createData()
        self._layout_variables()
        self._layout_constraints()
        self._allocate()
        # the start and target base poses, in the representation's coordinates
        self.boundary_x = np.stack([rep.from_pose(pin.XYZQUATToSE3(q[:7])) for q in (problem.start_q, problem.target_q)])
        self.boundary_nodes = np.array([0, self.n_nodes - 1])
        self.boundary_tangents = rep.tangent_maps(self.boundary_x)

    # ------------------------------------------------------------------ layout
    def _layout_variables(self) -> None:
        n, nx, nj, nv = self.n_nodes, self.nx, self.nj, self.nv
        base, joint, vel, acc, force, position, pair_node, pair_point = [], [], [], [], [], [], [], []
        offset = 0
        for k in range(n):
            for store, size in ((base, nx), (joint, nj), (vel, nv), (acc, nv)):
                store.append(np.arange(offset, offset + size))
                offset += size
            for j in np.flatnonzero(self.active[k]):
                force.append(np.arange(offset, offset + 3))
                position.append(np.arange(offset + 3, offset + 6))
                pair_node.append(k)
                pair_point.append(j)
                offset += 6
        self.n_variables = offset
        self.base_idx, self.joint_idx = np.array(base), np.array(joint)
        self.vel_idx, self.acc_idx = np.array(vel), np.array(acc)
        self.force_cols = np.array(force, dtype=int).reshape(-1, 3)
        self.pos_cols = np.array(position, dtype=int).reshape(-1, 3)
        self.pair_node = np.array(pair_node, dtype=int)
        self.pair_point = np.array(pair_point, dtype=int)
        self.pair_of = {(k, j): i for i, (k, j) in enumerate(zip(pair_node, pair_point))}
        self.force_idx = [{} for _ in range(n)]
        self.pos_idx = [{} for _ in range(n)]
        for i, (k, j) in enumerate(zip(pair_node, pair_point)):
            self.force_idx[k][j] = self.force_cols[i]
            self.pos_idx[k][j] = self.pos_cols[i]
        free = np.argwhere(~self.active)
        self.free_node, self.free_point = free[:, 0], free[:, 1]
        stays = [(self.pair_of[(k, j)], self.pair_of[(k + 1, j)]) for k, j in zip(pair_node, pair_point) if (k + 1, j) in self.pair_of]
        self.stay_from = np.array([a for a, _ in stays], dtype=int)
        self.stay_to = np.array([b for _, b in stays], dtype=int)
        # the variables no-slip and force-rate rows compare, at k + 1 and at k
        self.slip_cols = (self.pos_cols[self.stay_to, :2], self.pos_cols[self.stay_from, :2])
        self.rate_cols = (self.force_cols[self.stay_to], self.force_cols[self.stay_from])
        # the joints that carry contact points: their placements and Jacobians give every point's
        self.point_joints = sorted({int(j) for j in self.frame_joint})
        self.point_slot = np.array([self.point_joints.index(j) for j in self.frame_joint], dtype=int)
        self.pair_slot = self.point_slot[self.pair_point]
        self.force_slots = [(slot, joint) for slot, joint in enumerate(self.point_joints) if slot in set(self.pair_slot)]
        self.force_slot_index = np.array([slot for slot, _ in self.force_slots], dtype=int)
        self.pair_force_slot = np.searchsorted(self.force_slot_index, self.pair_slot)  # each pair's joint among those
        # per node, the force joints whose wrench to set: loaded now or at the node before (to clear it)
        loaded = np.zeros((n, len(self.force_slots)), dtype=bool)
        loaded[self.pair_node, self.pair_force_slot] = True
        self.wrench_updates = [np.flatnonzero(now | before).tolist() for now, before in zip(loaded, np.roll(loaded, 1, axis=0))]
        # pairs grouped by (node, force joint): a joint's wrench is the sum over its group, one reduceat
        self.wrench_order = np.lexsort((self.pair_force_slot, self.pair_node))
        group_key = (self.pair_node * len(self.force_slots) + self.pair_force_slot)[self.wrench_order]
        self.wrench_starts = np.flatnonzero(np.diff(group_key, prepend=-1))
        self.wrench_node = self.pair_node[self.wrench_order][self.wrench_starts]
        self.wrench_slot = self.pair_force_slot[self.wrench_order][self.wrench_starts]
        self.loaded_nodes = np.unique(self.pair_node)  # the nodes with a contact force (the others need no wrench terms)
        self.wrench_loaded_node = np.searchsorted(self.loaded_nodes, self.wrench_node)
        # a pair's joint-local wrench (f, r x f) = lever @ f for its offset r in the joint frame
        offsets = self.frame_offset[self.pair_point]
        self.pair_lever = np.concatenate([np.broadcast_to(np.eye(3), (len(offsets), 3, 3)), skew(offsets)], axis=1)

    def _layout_constraints(self) -> None:
        problem, rep = self.problem, self.rep
        n, nv, nj = self.n_nodes, self.nv, self.nj
        labels: list[RowLabel] = []
        lower: list[np.ndarray] = []
        upper: list[np.ndarray] = []
        count = 0

        def rows(kind, node, size, low, high, point=None):
            nonlocal count
            labels.append(RowLabel(kind, node, point, count, count + size))
            lower.append(np.broadcast_to(np.asarray(low, dtype=float), (size,)))
            upper.append(np.broadcast_to(np.asarray(high, dtype=float), (size,)))
            count += size
            return np.arange(count - size, count)

        effort = self.model.effortLimit[6:]
        torque_low = np.concatenate([np.zeros(6), -effort])
        torque_high = np.concatenate([np.zeros(6), effort])
        rate = problem.force_rate
        dyn, kin, fric, norm, clear = [], {}, {}, {}, {}
        velint, baseint, jointint, slip, rate_rows = [], [], [], {}, {}
        self.start_rows = rows("start", 0, rep.ndiff, 0.0, 0.0)
        for k in range(n):
            dyn.append(rows("dynamics", k, nv, torque_low, torque_high))
            for j, point in enumerate(self.points):
                if self.active[k, j]:
                    kin[k, j] = rows("kinematics", k, 3, 0.0, 0.0, point)
                    fric[k, j] = rows("friction", k, 4, 0.0, np.inf, point)
                    norm[k, j] = rows("force_norm", k, 1, -np.inf, self.force_bound_upper, point)
                else:
                    clear[k, j] = rows("clearance", k, 1, 0.0, np.inf, point)
            if k == n - 1:
                continue
            velint.append(rows("velocity_integration", k, nv, 0.0, 0.0))
            baseint.append(rows("base_integration", k, rep.ndiff, 0.0, 0.0))
            jointint.append(rows("joint_integration", k, nj, 0.0, 0.0))
            for j in np.flatnonzero(self.active[k] & self.active[k + 1]):
                slip[k, j] = rows("no_slip", k, 2, 0.0, 0.0, self.points[j])
                if rate is not None:
                    rate_rows[k, j] = rows("force_rate", k, 3, -rate, rate, self.points[j])
        self.target_rows = rows("target", n - 1, rep.ndiff, 0.0, 0.0)
        self.boundary_rows = np.stack([self.start_rows, self.target_rows])
        pairs = list(zip(self.pair_node, self.pair_point))
        stays = [(self.pair_node[a], self.pair_point[a]) for a in self.stay_from]
        self.dyn_rows = np.array(dyn)
        self.kin_rows = np.array([kin[p] for p in pairs], dtype=int).reshape(-1, 3)
        self.fric_rows = np.array([fric[p] for p in pairs], dtype=int).reshape(-1, 4)
        self.norm_rows = np.array([norm[p][0] for p in pairs], dtype=int)
        self.clear_rows = np.array([clear[k, j][0] for k, j in zip(self.free_node, self.free_point)], dtype=int)
        self.velint_rows = np.array(velint, dtype=int).reshape(-1, nv)
        self.baseint_rows = np.array(baseint, dtype=int).reshape(-1, rep.ndiff)
        self.jointint_rows = np.array(jointint, dtype=int).reshape(-1, nj)
        self.slip_rows = np.array([slip[p] for p in stays], dtype=int).reshape(-1, 2)
        self.rate_rows = np.array([rate_rows[p] for p in stays], dtype=int).reshape(-1, 3) if rate is not None else None
        self.n_constraints = count
        self.row_labels = labels
        self.constraint_lower = np.concatenate(lower)
        self.constraint_upper = np.concatenate(upper)

    def _allocate(self) -> None:
        """Workspace reused by every evaluation (shapes in the comments)."""
        n, nv, P, pairs = self.n_nodes, self.nv, len(self.points), len(self.pair_node)
        slots = len(self.point_joints)
        self.q = np.zeros((n, self.model.nq))  # (N+1, nq) configurations
        self.pair_jac = np.zeros((pairs, 3, nv))  # world-frame linear Jacobians of the points in contact
        self.height_jac = np.zeros((n, P, nv))  # height rows of every point's Jacobian (the free points' are read)
        self.pair_lever_t = np.zeros((pairs, 3, 6))  # [I, -[p]x]: a pair's point Jacobian from its joint's
        self.pair_lever_t[:, :, :3] = np.eye(3)
        self.height_lever = np.ones((n, P, 3))  # [1, -x, y]: a point's height row from J_vz, J_wy, J_wx
        self.point_pos = np.zeros((n, P, 3))  # world positions of the points
        self.pair_pos = np.zeros((pairs, 3))  # world positions of the points in contact
        self.joint_placement = np.zeros((n, slots, 4, 4))  # world_M_joint of the point joints, homogeneous
        self.joint_rot = self.joint_placement[:, :, :3, :3]  # views: rotations and positions
        self.joint_pos = self.joint_placement[:, :, :3, 3]
        self.world_jac = np.zeros((n, 6, nv))  # Pinocchio's data.J: every joint's axis in the world frame
        supports = np.array([support_dofs(self.model, joint) for joint in self.point_joints])  # (slots, nv)
        self.slot_support = supports.astype(float)
        # the RNEA derivatives of a run of nodes, written into the Jacobian while they are in the cache
        self.chunk = min(n, max(1, CHUNK_BYTES // (3 * nv * nv * 8)))
        self.dtau_dq = np.zeros((self.chunk, nv, nv))
        self.dtau_dv = np.zeros((self.chunk, nv, nv))
        self.mass = np.zeros((self.chunk, nv, nv))
        self.tau = np.zeros((n, nv))
        self.wrenches = np.zeros((n, len(self.force_slots), 6))  # joint-local contact wrenches of the force joints
        self.fext = pin.StdVec_Force()
        self.fext.extend([pin.Force.Zero() for _ in range(self.model.njoints)])
        self.fext_holds_last_node = True  # all zero: as after a pass whose last node carries no force
        self.section_time: dict[tuple[str, str], float] = defaultdict(float)
        self.state_z: np.ndarray | None = None  # the decision vector the workspace's state belongs to
        self.chain: IntegrationChain | None = None  # the base integration's value pass at that state

    def _lap(self, callback: str, section: str, since: float) -> float:
        """Add the time since ``since`` to (callback, section) of :attr:`section_time`; return now."""
        now = time.perf_counter()
        self.section_time[callback, section] += now - since
        return now

    # ------------------------------------------------------------------ bounds
    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the decision vector: limits, boundaries, terrain, force edges."""
        problem, model = self.problem, self.model
        low = np.full(self.n_variables, -np.inf)
        high = np.full(self.n_variables, np.inf)
        last = self.n_nodes - 1
        low[self.joint_idx] = model.lowerPositionLimit[7:]
        high[self.joint_idx] = model.upperPositionLimit[7:]
        low[self.vel_idx[:, 6:]] = -model.velocityLimit[6:]
        high[self.vel_idx[:, 6:]] = model.velocityLimit[6:]
        low[self.force_cols[:, 2]] = 0.0
        low[self.pos_cols[:, 2]] = high[self.pos_cols[:, 2]] = 0.0
        if problem.force_rate is not None:
            leaving = np.array([k < last and not self.active[k + 1, j] for k, j in zip(self.pair_node, self.pair_point)], dtype=bool)
            cols = self.force_cols[leaving]
            low[cols] = np.maximum(low[cols], -problem.force_rate)
            high[cols] = problem.force_rate
        for k, q in ((0, problem.start_q), (last, problem.target_q)):
            low[self.joint_idx[k]] = high[self.joint_idx[k]] = q[7:]
            low[self.vel_idx[k]] = high[self.vel_idx[k]] = 0.0
        low[self.acc_idx[last]] = high[self.acc_idx[last]] = 0.0
        return low, high

    # ------------------------------------------------------------------ pattern
    def build_pattern(self) -> tuple[SparsePattern, np.ndarray]:
        """The Jacobian's fixed pattern, and the data array with its constant blocks already written."""
        model, h = self.model, self.problem.h
        pattern = SparsePattern(self.n_constraints, self.n_variables)
        tree = tree_pattern(model)
        constant: list[tuple[Block, np.ndarray]] = []
        self.blocks: dict[str, Block] = {}
        self.gathers: dict[str, Gather] = {}

        def add(name, rows, cols, mask=None, value=None):
            block = pattern.add(rows, cols, mask)
            if value is not None:
                constant.append((block, value))
            elif name is not None:
                self.blocks[name] = block

        def add_per_joint(name, slot_of, rows, cols, mask_of_support, source_shape, offset=(0, 0), transposed=False, items=None):
            """One block per joint that carries points (its points share its support pattern), over the
            pairs or free points (``slot_of`` gives each one's joint slot) that it holds; all of them read
            with one gather from a source (``items`` indexes it; default the pairs or free points themselves)."""
            parts = []
            for slot, support in enumerate(self.slot_support.astype(bool)):
                chosen = np.flatnonzero(slot_of == slot)
                if chosen.size:
                    block = pattern.add(rows[chosen], cols[chosen], mask_of_support(support))
                    parts.append(block.gather(chosen if items is None else items[chosen], source_shape, offset, transposed))
            if parts:
                self.gathers[name] = Gather.join(parts)

        eye3, eye2 = np.eye(3, dtype=bool), np.eye(2, dtype=bool)
        last = self.n_nodes - 1
        add("boundary", self.boundary_rows, self.base_idx[self.boundary_nodes])
        add("dyn_base", self.dyn_rows, self.base_idx)
        add("dyn_joint", self.dyn_rows, self.joint_idx, tree[:, 6:])
        add("dyn_vel", self.dyn_rows, self.vel_idx, tree)
        add("dyn_acc", self.dyn_rows, self.acc_idx, tree)
        pair_dyn_rows = self.dyn_rows[self.pair_node]
        nv = self.nv
        add_per_joint("dyn_force", self.pair_slot, pair_dyn_rows, self.force_cols, lambda support: np.repeat(support[:, None], 3, axis=1),
                      (3, nv), transposed=True)
        add_per_joint("kin_joint", self.pair_slot, self.kin_rows, self.joint_idx[self.pair_node], lambda support: np.tile(support[6:], (3, 1)),
                      (3, nv), (0, 6))
        clear_rows = self.clear_rows[:, None]
        free_items = self.free_node * len(self.points) + self.free_point  # free points on the (node, point) grid
        add_per_joint("clear_joint", self.point_slot[self.free_point], clear_rows, self.joint_idx[self.free_node], lambda support: support[None, 6:],
                      (1, nv), (0, 6), items=free_items)
        if len(self.free_node):
            add("clear_base", clear_rows, self.base_idx[self.free_node])
        if len(self.pair_node):
            add("kin_base", self.kin_rows, self.base_idx[self.pair_node])
            add(None, self.kin_rows, self.pos_cols, eye3, -np.eye(3))
            add(None, self.fric_rows, self.force_cols, None, self.friction)
            add("norm", self.norm_rows[:, None], self.force_cols)
        if last > 0:
            nj = self.nj
            add(None, self.velint_rows, self.vel_idx[1:], np.eye(nv, dtype=bool), np.eye(nv))
            add(None, self.velint_rows, self.vel_idx[:-1], np.eye(nv, dtype=bool), -np.eye(nv))
            add(None, self.velint_rows, self.acc_idx[:-1], np.eye(nv, dtype=bool), -h * np.eye(nv))
            add("int_base", self.baseint_rows, self.base_idx[:-1])
            add("int_twist", self.baseint_rows, self.vel_idx[1:, :6])
            add("int_next", self.baseint_rows, self.base_idx[1:])
            add(None, self.jointint_rows, self.joint_idx[1:], np.eye(nj, dtype=bool), np.eye(nj))
            add(None, self.jointint_rows, self.joint_idx[:-1], np.eye(nj, dtype=bool), -np.eye(nj))
            add(None, self.jointint_rows, self.vel_idx[1:, 6:], np.eye(nj, dtype=bool), -h * np.eye(nj))
        if len(self.stay_from):
            add(None, self.slip_rows, self.pos_cols[self.stay_to, :2], eye2, np.eye(2))
            add(None, self.slip_rows, self.pos_cols[self.stay_from, :2], eye2, -np.eye(2))
            if self.rate_rows is not None:
                add(None, self.rate_rows, self.force_cols[self.stay_to], eye3, np.eye(3))
                add(None, self.rate_rows, self.force_cols[self.stay_from], eye3, -np.eye(3))
        pattern.freeze()
        self.loaded_entries = {name: self.blocks[name].entries(self.loaded_nodes) for name in ("dyn_base", "dyn_joint")}
        data = np.zeros(pattern.nnz)
        for block, value in constant:
            block.write(data, np.broadcast_to(value, (block.count,) + block.shape))
        return pattern, data

    # ------------------------------------------------------------------ Pinocchio passes
    def _configure(self, z: np.ndarray) -> np.ndarray:
        """(N+1, nq) Pinocchio configurations of all nodes, in the workspace ``self.q``."""
        self.q[:, :7] = self.rep.configs(z[self.base_idx])
        self.q[:, 7:] = z[self.joint_idx]
        return self.q

    def _kinematics(self, q: np.ndarray) -> None:
        """Node by node, forward kinematics and the placements of the point joints; then for all nodes
        at once every point's world position p = R r + t."""
        model, data, joints = self.model, self.data_kin, self.point_joints
        for k in range(self.n_nodes):
            pin.forwardKinematics(model, data, q[k])
            placements = data.oMi.tolist()  # references into data, read at once: faster than indexing oMi
            self.joint_placement[k] = [placements[joint].homogeneous for joint in joints]
        rotation = self.joint_rot[:, self.point_slot]
        self.point_pos[:] = np.einsum("kpij,pj->kpi", rotation, self.frame_offset) + self.joint_pos[:, self.point_slot]
        self.pair_pos = self.point_pos[self.pair_node, self.pair_point]  # (pairs, 3): the points in contact

    def _point_jacobians(self) -> None:
        """From Pinocchio's world-frame joint Jacobians J (data.J of each node), as batched products:
        the linear Jacobians [I, -[p]x] J of the points in contact, and the height rows
        J_vz - x J_wy + y J_wx of every point on the (node, point) grid. Valid over each point's
        support: the blocks read no other column."""
        jac = self.world_jac
        if len(self.pair_node):
            self.pair_lever_t[:, :, 3:] = -skew(self.pair_pos)
            np.matmul(self.pair_lever_t, jac[self.pair_node], out=self.pair_jac)
        if len(self.free_node):
            self.height_lever[:, :, 1] = -self.point_pos[:, :, 0]
            self.height_lever[:, :, 2] = self.point_pos[:, :, 1]
            np.matmul(self.height_lever, jac[:, [2, 4, 3]], out=self.height_jac)

    def _joint_forces(self, z: np.ndarray) -> None:
        """Contact forces as Pinocchio joint-local wrenches on the joints that carry them, into the workspace
        ``wrenches`` (N+1, len(force_slots), 6); the entries of unloaded joints stay zero."""
        if len(self.pair_node):
            rotation = self.joint_rot[self.pair_node, self.pair_slot]
            local_force = np.einsum("pji,pj->pi", rotation, z[self.force_cols])
            wrench = np.einsum("pij,pj->pi", self.pair_lever, local_force)[self.wrench_order]
            self.wrenches[self.wrench_node, self.wrench_slot] = np.add.reduceat(wrench, self.wrench_starts)

    def _dynamics(self, z: np.ndarray, derivatives: bool, write_chunk=None) -> None:
        """Per node: inverse dynamics with the contact wrenches, or its derivatives and the world-frame
        joint Jacobians they compute on the way (data.J, the same as computeJointJacobians'). The
        derivatives of each run of ``self.chunk`` nodes go to ``write_chunk(first, count)`` from the
        chunk buffers ``dtau_dq``, ``dtau_dv``, ``mass`` (large horizons' would not fit in the cache)."""
        q, wrenches = self.q, self.wrenches
        model, data, fext = self.model, self.data_dyn, self.fext
        forces = [fext[joint] for _, joint in self.force_slots]  # references into fext
        v, a = z[self.vel_idx], z[self.acc_idx]
        if not self.fext_holds_last_node:  # a pass stopped midway: clear every wrench, then set node 0's
            for force in forces:
                force.setZero()
        self.fext_holds_last_node = False
        for k, updates in enumerate(self.wrench_updates):  # the node before node 0 is the last one
            for i in updates:
                forces[i].vector = wrenches[k, i]
            if derivatives:
                i = k % self.chunk
                self.dtau_dq[i], self.dtau_dv[i], self.mass[i] = pin.computeRNEADerivatives(model, data, q[k], v[k], a[k], fext)
                self.world_jac[k] = data.J
                if i == self.chunk - 1 or k == self.n_nodes - 1:
                    write_chunk(k - i, i + 1)
            else:
                self.tau[k] = pin.rnea(model, data, q[k], v[k], a[k], fext)
        self.fext_holds_last_node = True

    # ------------------------------------------------------------------ values
    def _state(self, z: np.ndarray, callback: str, since: float) -> float:
        """Configurations, joint placements, point positions and contact wrenches of all nodes at z, in
        the workspace; kept for the next callback at the same z (Ipopt asks for the Jacobian where it
        last evaluated the constraints), so the forward kinematics runs once per state. Returns the lap time."""
        if self.state_z is not None and np.array_equal(z, self.state_z):
            return since
        self.state_z = self.chain = None  # until the state is complete; the chain, until the constraints
        q = self._configure(z)
        tic = self._lap(callback, "configure", since)
        self._kinematics(q)
        self._joint_forces(z)
        self.state_z = z.copy()
        return self._lap(callback, "kinematics", tic)

    def constraints(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the constraint vector (m,) at z into ``out``."""
        rep, h, last = self.rep, self.problem.h, self.n_nodes - 1
        tic = self._state(z, "constraints", time.perf_counter())
        self._dynamics(z, derivatives=False)
        out[self.dyn_rows] = self.tau
        tic = self._lap("constraints", "dynamics", tic)
        force = z[self.force_cols]
        out[self.kin_rows] = self.pair_pos - z[self.pos_cols]
        out[self.fric_rows] = force @ self.friction.T
        out[self.norm_rows] = self._force_bound(force)[0]
        out[self.clear_rows] = self.point_pos[self.free_node, self.free_point, 2]
        if len(self.stay_from):
            out[self.slip_rows] = z[self.slip_cols[0]] - z[self.slip_cols[1]]
            if self.rate_rows is not None:
                out[self.rate_rows] = z[self.rate_cols[0]] - z[self.rate_cols[1]]
        tic = self._lap("constraints", "contacts", tic)
        out[self.boundary_rows] = rep.difference_batch(self.boundary_x, z[self.base_idx[self.boundary_nodes]], False)[0]
        if last > 0:
            x, v, s = z[self.base_idx], z[self.vel_idx], z[self.joint_idx]
            out[self.velint_rows] = v[1:] - v[:-1] - h * z[self.acc_idx[:-1]]
            out[self.jointint_rows] = s[1:] - s[:-1] - h * v[1:, 6:]
            self.chain = rep.integration_chain(x, v[1:, :6], h)  # kept for the Jacobian at this state
            out[self.baseint_rows] = self.chain.residual
        self._lap("constraints", "integration", tic)
        return out

    # ------------------------------------------------------------------ Jacobian
    def jacobian(self, z: np.ndarray, data: np.ndarray) -> np.ndarray:
        """Write the non-constant Jacobian entries at z into ``data`` (constant ones stay as built)."""
        rep, blocks, h, last = self.rep, self.blocks, self.problem.h, self.n_nodes - 1
        tic = time.perf_counter()
        x = z[self.base_idx]
        tangent = rep.tangent_maps(x)  # (N+1, 6, nx)
        tic = self._state(z, "jacobian", self._lap("jacobian", "configure", tic))

        def write_chunk(first, count):
            dq = self.dtau_dq[:count]
            blocks["dyn_base"].write(data, dq[:, :, :6] @ tangent[first : first + count], first)
            blocks["dyn_joint"].write(data, dq[:, :, 6:], first)
            blocks["dyn_vel"].write(data, self.dtau_dv[:count], first)
            blocks["dyn_acc"].write(data, self.mass[:count], first)  # computeRNEADerivatives fills all of M (pin 4.1)

        self._dynamics(z, True, write_chunk)
        if len(self.pair_node):
            term = self._force_rotation_term(z)
            blocks["dyn_base"].subtract(data, term[:, :, :6] @ tangent[self.loaded_nodes], self.loaded_entries["dyn_base"])
            blocks["dyn_joint"].subtract(data, term[:, :, 6:], self.loaded_entries["dyn_joint"])
        tic = self._lap("jacobian", "dynamics", tic)
        self._point_jacobians()
        tic = self._lap("jacobian", "kinematics", tic)
        if len(self.pair_node):
            blocks["kin_base"].write(data, self.pair_jac[:, :, :6] @ tangent[self.pair_node])
            self.gathers["dyn_force"].write(data, self.pair_jac, negate=True)
            self.gathers["kin_joint"].write(data, self.pair_jac)
            blocks["norm"].write(data, self._force_bound(z[self.force_cols])[1][:, None, :])
        if len(self.free_node):
            blocks["clear_base"].write(data, self.height_jac[self.free_node, self.free_point, None, :6] @ tangent[self.free_node])
            self.gathers["clear_joint"].write(data, self.height_jac)
        tic = self._lap("jacobian", "contacts", tic)
        ends = self.boundary_nodes
        blocks["boundary"].write(data, rep.difference_batch(self.boundary_x, x[ends], tangents=(self.boundary_tangents, tangent[ends]))[2])
        if last > 0:
            _, d_x, d_twist, d_next = rep.integration_residuals(x, z[self.vel_idx[1:, :6]], h, tangents=tangent, chain=self.chain)
            blocks["int_base"].write(data, d_x)
            blocks["int_twist"].write(data, d_twist)
            blocks["int_next"].write(data, d_next)
        self._lap("jacobian", "integration", tic)
        return data

    def _force_bound(self, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force-bound rows of the (pairs, 3) forces in the problem's form, and their gradients (pairs, 3)."""
        squared = np.einsum("pi,pi->p", force, force)
        if self.force_bound_form == "squared":
            return squared, 2.0 * force
        if self.force_bound_form == "scaled":
            limit = self.problem.force_limit
            return squared / limit, (2.0 / limit) * force
        norm = np.sqrt(squared + FORCE_NORM_SMOOTHING**2)
        return norm, force / norm[:, None]

    def _force_rotation_term(self, z: np.ndarray) -> np.ndarray:
        """(nodes with contacts, nv, nv): d(J^T f)/dq that Pinocchio leaves out. It holds each contact force fixed in its
        joint's frame; a world-frame force f at world point p turns in that frame under q (+) dq. Over
        the joint's support, with J Pinocchio's world-frame joint Jacobian (data.J), the term is
        J^T [[f]x; [p]x [f]x] J_ang, summed over the joint's points in contact."""
        force = z[self.force_cols][self.wrench_order]
        point = self.pair_pos[self.wrench_order]
        coupling = np.empty((len(force), 6, 3))
        coupling[:, :3] = skew(force)
        coupling[:, 3:] = force[:, :, None] * point[:, None, :]  # [p]x [f]x = f p^T - (p . f) I
        coupling[:, [3, 4, 5], [0, 1, 2]] -= np.einsum("pi,pi->p", point, force)[:, None]
        nodes = self.loaded_nodes
        n, joints, nv = len(nodes), len(self.force_slots), self.nv
        summed = np.zeros((n, joints, 6, 3))
        summed[self.wrench_loaded_node, self.wrench_slot] = np.add.reduceat(coupling, self.wrench_starts)
        jac = self.world_jac[nodes, None] * self.slot_support[self.force_slot_index][None, :, None, :]  # (n, joints, 6, nv)
        turned = summed @ jac[:, :, 3:]
        return jac.reshape(n, joints * 6, nv).transpose(0, 2, 1) @ turned.reshape(n, joints * 6, nv)

    # ------------------------------------------------------------------ cost
    def cost(self, z: np.ndarray) -> float:
        """sum_k w_q |s_k - s_stance|^2 + w_a |a_joints,k|^2."""
        problem = self.problem
        posture = z[self.joint_idx] - problem.robot.stance_q[7:]
        return float(problem.w_q * np.sum(posture**2) + problem.w_a * np.sum(z[self.acc_idx[:, 6:]] ** 2))

    def cost_gradient(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[:] = 0.0
        out[self.joint_idx] = 2.0 * self.problem.w_q * (z[self.joint_idx] - self.problem.robot.stance_q[7:])
        out[self.acc_idx[:, 6:]] = 2.0 * self.problem.w_a * z[self.acc_idx[:, 6:]]
        return out

    # ------------------------------------------------------------------ trajectory
    def trajectory(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Pinocchio-format trajectory of z: q, v, a (N+1, nq / nv), tau (N+1, nj), forces and positions
        (N+1, P, 3) of the robot's contact points (clearance points left out)."""
        self._state(z, "trajectory", time.perf_counter())
        self._dynamics(z, derivatives=False)
        forces = np.zeros((self.n_nodes, len(self.points), 3))
        forces[self.pair_node, self.pair_point] = z[self.force_cols]
        contact = slice(0, self.n_contact_points)
        return dict(q=self.q.copy(), v=z[self.vel_idx], a=z[self.acc_idx], tau=self.tau[:, 6:].copy(),
                    forces=forces[:, contact], positions=self.point_pos[:, contact].copy())

    # ------------------------------------------------------------------ inspection
    def rows_of(self, kind: str, node: int | None = None) -> list[RowLabel]:
        """Labels of the rows of one constraint kind (optionally at one node)."""
        return [label for label in self.row_labels if label.kind == kind and (node is None or label.node == node)]

    def most_violated(self, z: np.ndarray, count: int = 10) -> list[tuple[float, RowLabel, int]]:
        """The ``count`` most violated constraint rows at z: (violation, label, row)."""
        g = self.constraints(z, np.zeros(self.n_constraints))
        violation = np.maximum(self.constraint_lower - g, g - self.constraint_upper).clip(min=0.0)
        worst = np.argsort(violation)[::-1][:count]
        return [(float(violation[r]), self.label_of_row(int(r)), int(r)) for r in worst if violation[r] > 0]

    def label_of_row(self, row: int) -> RowLabel:
        for label in self.row_labels:
            if label.start <= row < label.stop:
                return label
        raise IndexError(f"no constraint row {row}")
