"""The direct transcription of a :class:`~lietraj.problem.Problem`: variable and constraint layout,
bounds, the fixed Jacobian pattern, and the evaluation of constraints, cost and their derivatives.

Decision vector, node after node (k = 0..N)::

    [ x_k (nx: base, the representation's coordinates) | s_k (nj: joint positions)
      | v_k (nv) | a_k (nv) | per contact point in contact at k: f (3, world) , c (3, world) ]

Constraint vector, node after node (rows named in :attr:`Transcription.row_labels`)::

    start boundary (ndiff) at the very beginning, then per node k:
      dynamics (nv: 6 base rows = 0, joint torques within effort limits)
      per contact point: kinematics FK(q) - c = 0 (3), friction pyramid (4, >= 0), |f|^2 <= (1.5 m g)^2 (1)
      per free point: clearance FK_z(q) >= 0 (1)
      if k < N: velocity integration (nv), configuration integration (ndiff + nj),
        per point in contact at k and k+1: no slip in x, y (2), force rate (3, if bounded)
    target boundary (ndiff) at the very end.

Every Pinocchio derivative is w.r.t. the local tangent q (+) dq; the base columns
are chained to the representation's coordinates by ``tangent_map``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .assembly import SparsePattern
from .problem import Problem
from .representations.lie import skew

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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
    supports = [set(model.supports[j]) for j in range(model.njoints)]
    related = np.zeros((model.njoints, model.njoints), dtype=bool)
    for j in range(model.njoints):
        for ancestor in supports[j]:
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
    """Layout, bounds, Jacobian pattern and evaluation of one problem."""

    def __init__(self, problem: Problem):
        self.problem = problem
        robot, rep = problem.robot, problem.representation
        self.model = model = robot.model
        self.rep = rep
        self.nx, self.nv = rep.nx, model.nv
        self.nj = model.nv - 6
        self.points = robot.contact_points
        self.frame_ids = [robot.frame_id(p) for p in self.points]
        self.frame_joint = [model.frames[f].parentJoint for f in self.frame_ids]
        self.frame_offset = [model.frames[f].placement.translation.copy() for f in self.frame_ids]
        self.active = problem.in_contact()
        self.data_kin = model.createData()
        self.data_dyn = model.createData()
        self.q = pin.neutral(model)
        self._layout_variables()
        self._layout_constraints()
        self.start_x = rep.from_pose(pin.XYZQUATToSE3(problem.start_q[:7]))
        self.target_x = rep.from_pose(pin.XYZQUATToSE3(problem.target_q[:7]))

    # ------------------------------------------------------------------ layout
    def _layout_variables(self) -> None:
        n_nodes, nx, nj, nv = self.problem.n_nodes, self.nx, self.nj, self.nv
        self.base_idx, self.joint_idx, self.vel_idx, self.acc_idx = [], [], [], []
        self.force_idx: list[dict[int, np.ndarray]] = []
        self.pos_idx: list[dict[int, np.ndarray]] = []
        offset = 0
        for k in range(n_nodes):
            for store, size in ((self.base_idx, nx), (self.joint_idx, nj), (self.vel_idx, nv), (self.acc_idx, nv)):
                store.append(np.arange(offset, offset + size))
                offset += size
            forces, positions = {}, {}
            for j in np.flatnonzero(self.active[k]):
                forces[j] = np.arange(offset, offset + 3)
                positions[j] = np.arange(offset + 3, offset + 6)
                offset += 6
            self.force_idx.append(forces)
            self.pos_idx.append(positions)
        self.n_variables = offset
        self.joint_all = np.array(self.joint_idx)
        self.acc_joint_all = np.array(self.acc_idx)[:, 6:]

    def _layout_constraints(self) -> None:
        problem, model, rep = self.problem, self.model, self.rep
        n_nodes, nv, nj, nx = problem.n_nodes, self.nv, self.nj, self.nx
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

        effort = model.effortLimit[6:]
        torque_low = np.concatenate([np.zeros(6), -effort])
        torque_high = np.concatenate([np.zeros(6), effort])
        rate = problem.force_rate
        self.dyn_rows, self.kin_rows, self.fric_rows, self.norm_rows, self.clear_rows = [], [], [], [], []
        self.velint_rows, self.baseint_rows, self.jointint_rows, self.slip_rows, self.rate_rows = [], [], [], [], []
        self.start_rows = rows("start", 0, rep.ndiff, 0.0, 0.0)
        for k in range(n_nodes):
            self.dyn_rows.append(rows("dynamics", k, nv, torque_low, torque_high))
            kin, fric, norm, clear = {}, {}, {}, {}
            for j, point in enumerate(self.points):
                if self.active[k, j]:
                    kin[j] = rows("kinematics", k, 3, 0.0, 0.0, point)
                    fric[j] = rows("friction", k, 4, 0.0, np.inf, point)
                    norm[j] = rows("force_norm", k, 1, -np.inf, problem.force_limit**2, point)
                else:
                    clear[j] = rows("clearance", k, 1, 0.0, np.inf, point)
            self.kin_rows.append(kin)
            self.fric_rows.append(fric)
            self.norm_rows.append(norm)
            self.clear_rows.append(clear)
            if k == n_nodes - 1:
                continue
            self.velint_rows.append(rows("velocity_integration", k, nv, 0.0, 0.0))
            self.baseint_rows.append(rows("base_integration", k, rep.ndiff, 0.0, 0.0))
            self.jointint_rows.append(rows("joint_integration", k, nj, 0.0, 0.0))
            slip, rate_rows = {}, {}
            for j in np.flatnonzero(self.active[k] & self.active[k + 1]):
                slip[j] = rows("no_slip", k, 2, 0.0, 0.0, self.points[j])
                if rate is not None:
                    rate_rows[j] = rows("force_rate", k, 3, -rate, rate, self.points[j])
            self.slip_rows.append(slip)
            self.rate_rows.append(rate_rows)
        self.target_rows = rows("target", n_nodes - 1, rep.ndiff, 0.0, 0.0)
        self.n_constraints = count
        self.row_labels = labels
        self.constraint_lower = np.concatenate(lower)
        self.constraint_upper = np.concatenate(upper)

    # ------------------------------------------------------------------ bounds
    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the decision vector: limits, boundaries, terrain, force edges."""
        problem, model = self.problem, self.model
        low = np.full(self.n_variables, -np.inf)
        high = np.full(self.n_variables, np.inf)
        last = problem.n_nodes - 1
        velocity_limit = model.velocityLimit[6:]
        for k in range(problem.n_nodes):
            low[self.joint_idx[k]] = model.lowerPositionLimit[7:]
            high[self.joint_idx[k]] = model.upperPositionLimit[7:]
            low[self.vel_idx[k][6:]] = -velocity_limit
            high[self.vel_idx[k][6:]] = velocity_limit
            for j, index in self.force_idx[k].items():
                low[index[2]] = 0.0
                leaves = k < last and not self.active[k + 1, j]
                if problem.force_rate is not None and leaves:
                    low[index] = np.maximum(low[index], -problem.force_rate)
                    high[index] = problem.force_rate
            for index in self.pos_idx[k].values():
                low[index[2]] = high[index[2]] = 0.0
        for k, q in ((0, problem.start_q), (last, problem.target_q)):
            low[self.joint_idx[k]] = high[self.joint_idx[k]] = q[7:]
            low[self.vel_idx[k]] = high[self.vel_idx[k]] = 0.0
        low[self.acc_idx[last]] = high[self.acc_idx[last]] = 0.0
        return low, high

    # ------------------------------------------------------------------ pattern
    def build_pattern(self) -> tuple[SparsePattern, np.ndarray]:
        """The Jacobian's fixed pattern, and the data array with its constant blocks already written."""
        model, rep, h = self.model, self.rep, self.problem.h
        pattern = SparsePattern(self.n_constraints, self.n_variables)
        tree = tree_pattern(model)
        eye = np.eye
        constant = []
        self.blocks = blocks = {}

        def add(name, rows, cols, mask=None, value=None):
            block = pattern.add(rows, cols, mask)
            if value is None:
                blocks[name] = block
            else:
                constant.append((block, np.broadcast_to(value, block.shape)))

        supports = [support_dofs(model, joint) for joint in self.frame_joint]
        friction = np.array([[1, 0, self.problem.mu], [-1, 0, self.problem.mu], [0, 1, self.problem.mu], [0, -1, self.problem.mu]], dtype=float)
        last = self.problem.n_nodes - 1
        add(("start",), self.start_rows, self.base_idx[0])
        add(("target",), self.target_rows, self.base_idx[last])
        for k in range(self.problem.n_nodes):
            rows = self.dyn_rows[k]
            add(("dyn_base", k), rows, self.base_idx[k])
            add(("dyn_joint", k), rows, self.joint_idx[k], tree[:, 6:])
            add(("dyn_vel", k), rows, self.vel_idx[k], tree)
            add(("dyn_acc", k), rows, self.acc_idx[k], tree)
            for j, force in self.force_idx[k].items():
                add(("dyn_force", k, j), rows, force, np.repeat(supports[j][:, None], 3, axis=1))
                add(("kin_base", k, j), self.kin_rows[k][j], self.base_idx[k])
                add(("kin_joint", k, j), self.kin_rows[k][j], self.joint_idx[k], np.tile(supports[j][6:], (3, 1)))
                add(None, self.kin_rows[k][j], self.pos_idx[k][j], value=-eye(3))
                add(None, self.fric_rows[k][j], force, value=friction)
                add(("norm", k, j), self.norm_rows[k][j], force)
            for j, row in self.clear_rows[k].items():
                add(("clear_base", k, j), row, self.base_idx[k])
                add(("clear_joint", k, j), row, self.joint_idx[k], supports[j][None, 6:])
            if k == last:
                continue
            rows = self.velint_rows[k]
            add(None, rows, self.vel_idx[k + 1], eye(self.nv, dtype=bool), eye(self.nv))
            add(None, rows, self.vel_idx[k], eye(self.nv, dtype=bool), -eye(self.nv))
            add(None, rows, self.acc_idx[k], eye(self.nv, dtype=bool), -h * eye(self.nv))
            rows = self.baseint_rows[k]
            add(("int_base", k), rows, self.base_idx[k])
            add(("int_twist", k), rows, self.vel_idx[k + 1][:6])
            add(("int_next", k), rows, self.base_idx[k + 1])
            rows = self.jointint_rows[k]
            diagonal = eye(self.nj, dtype=bool)
            add(None, rows, self.joint_idx[k + 1], diagonal, eye(self.nj))
            add(None, rows, self.joint_idx[k], diagonal, -eye(self.nj))
            add(None, rows, self.vel_idx[k + 1][6:], diagonal, -h * eye(self.nj))
            for j, row in self.slip_rows[k].items():
                add(None, row, self.pos_idx[k + 1][j][:2], eye(2, dtype=bool), eye(2))
                add(None, row, self.pos_idx[k][j][:2], eye(2, dtype=bool), -eye(2))
            for j, row in self.rate_rows[k].items():
                add(None, row, self.force_idx[k + 1][j], eye(3, dtype=bool), eye(3))
                add(None, row, self.force_idx[k][j], eye(3, dtype=bool), -eye(3))
        pattern.freeze()
        data = np.zeros(pattern.nnz)
        for block, value in constant:
            block.write(data, value)
        return pattern, data

    # ------------------------------------------------------------------ node kinematics
    def _configure(self, z: np.ndarray, k: int) -> np.ndarray:
        """Pinocchio configuration of node k, written into the shared buffer ``self.q``."""
        self.q[:7] = self.rep.config(z[self.base_idx[k]])
        self.q[7:] = z[self.joint_idx[k]]
        return self.q

    def _external_forces(self, z: np.ndarray, k: int) -> tuple[pin.StdVec_Force, dict[int, np.ndarray]]:
        """Contact forces of node k as Pinocchio joint-local forces; also each point's local force f_l."""
        fext = pin.StdVec_Force()
        fext.extend([pin.Force.Zero() for _ in range(self.model.njoints)])
        local = {}
        for j, index in self.force_idx[k].items():
            joint = self.frame_joint[j]
            f_local = self.data_kin.oMi[joint].rotation.T @ z[index]
            local[j] = f_local
            fext[joint] = fext[joint] + pin.Force(f_local, np.cross(self.frame_offset[j], f_local))
        return fext, local

    # ------------------------------------------------------------------ values
    def constraints(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the constraint vector (m,) at z into ``out``."""
        model, rep, dk, dd = self.model, self.rep, self.data_kin, self.data_dyn
        h, last = self.problem.h, self.problem.n_nodes - 1
        out[self.start_rows] = rep.difference(self.start_x, z[self.base_idx[0]])[0]
        out[self.target_rows] = rep.difference(self.target_x, z[self.base_idx[last]])[0]
        for k in range(self.problem.n_nodes):
            q = self._configure(z, k)
            pin.framesForwardKinematics(model, dk, q)
            fext, _ = self._external_forces(z, k)
            out[self.dyn_rows[k]] = pin.rnea(model, dd, q, z[self.vel_idx[k]], z[self.acc_idx[k]], fext)
            for j, index in self.force_idx[k].items():
                force = z[index]
                out[self.kin_rows[k][j]] = dk.oMf[self.frame_ids[j]].translation - z[self.pos_idx[k][j]]
                out[self.fric_rows[k][j]] = self.problem.mu * force[2] + np.array([force[0], -force[0], force[1], -force[1]])
                out[self.norm_rows[k][j]] = force @ force
            for j, row in self.clear_rows[k].items():
                out[row] = dk.oMf[self.frame_ids[j]].translation[2]
            if k == last:
                continue
            v_next = z[self.vel_idx[k + 1]]
            out[self.velint_rows[k]] = v_next - z[self.vel_idx[k]] - h * z[self.acc_idx[k]]
            out[self.baseint_rows[k]] = rep.integration_residual(z[self.base_idx[k]], v_next[:6], z[self.base_idx[k + 1]], h)[0]
            out[self.jointint_rows[k]] = z[self.joint_idx[k + 1]] - z[self.joint_idx[k]] - h * v_next[6:]
            for j, row in self.slip_rows[k].items():
                out[row] = z[self.pos_idx[k + 1][j][:2]] - z[self.pos_idx[k][j][:2]]
            for j, row in self.rate_rows[k].items():
                out[row] = z[self.force_idx[k + 1][j]] - z[self.force_idx[k][j]]
        return out

    # ------------------------------------------------------------------ Jacobian
    def jacobian(self, z: np.ndarray, data: np.ndarray) -> np.ndarray:
        """Write the non-constant Jacobian entries at z into ``data`` (constant ones stay as built)."""
        model, rep, dk, dd, blocks = self.model, self.rep, self.data_kin, self.data_dyn, self.blocks
        h, last = self.problem.h, self.problem.n_nodes - 1
        blocks[("start",)].write(data, rep.difference(self.start_x, z[self.base_idx[0]])[2])
        blocks[("target",)].write(data, rep.difference(self.target_x, z[self.base_idx[last]])[2])
        for k in range(self.problem.n_nodes):
            x = z[self.base_idx[k]]
            tangent = rep.tangent_map(x)
            q = self._configure(z, k)
            pin.computeJointJacobians(model, dk, q)
            pin.updateFramePlacements(model, dk)
            fext, local = self._external_forces(z, k)
            pin.computeRNEADerivatives(model, dd, q, z[self.vel_idx[k]], z[self.acc_idx[k]], fext)
            dtau_dq = dd.dtau_dq.copy()
            for joint in {self.frame_joint[j] for j in local}:
                coupling = np.zeros((6, 3))
                for j, f_local in local.items():
                    if self.frame_joint[j] == joint:
                        f_cross = skew(f_local)
                        coupling[:3] += f_cross
                        coupling[3:] += skew(self.frame_offset[j]) @ f_cross
                jac = pin.getJointJacobian(model, dk, joint, pin.ReferenceFrame.LOCAL)
                dtau_dq -= jac.T @ coupling @ jac[3:]
            mass = np.triu(dd.M) + np.triu(dd.M, 1).T
            blocks[("dyn_base", k)].write(data, dtau_dq[:, :6] @ tangent)
            blocks[("dyn_joint", k)].write(data, dtau_dq[:, 6:])
            blocks[("dyn_vel", k)].write(data, dd.dtau_dv)
            blocks[("dyn_acc", k)].write(data, mass)
            for j, index in self.force_idx[k].items():
                point_jac = pin.getFrameJacobian(model, dk, self.frame_ids[j], LWA)[:3]
                blocks[("dyn_force", k, j)].write(data, -point_jac.T)
                blocks[("kin_base", k, j)].write(data, point_jac[:, :6] @ tangent)
                blocks[("kin_joint", k, j)].write(data, point_jac[:, 6:])
                blocks[("norm", k, j)].write(data, 2.0 * z[index])
            for j in self.clear_rows[k]:
                point_jac = pin.getFrameJacobian(model, dk, self.frame_ids[j], LWA)[2:3]
                blocks[("clear_base", k, j)].write(data, point_jac[:, :6] @ tangent)
                blocks[("clear_joint", k, j)].write(data, point_jac[:, 6:])
            if k == last:
                continue
            _, d_x, d_twist, d_next = rep.integration_residual(x, z[self.vel_idx[k + 1][:6]], z[self.base_idx[k + 1]], h)
            blocks[("int_base", k)].write(data, d_x)
            blocks[("int_twist", k)].write(data, d_twist)
            blocks[("int_next", k)].write(data, d_next)
        return data

    # ------------------------------------------------------------------ cost
    def cost(self, z: np.ndarray) -> float:
        """sum_k w_q |s_k - s_stance|^2 + w_a |a_joints,k|^2."""
        problem = self.problem
        posture = z[self.joint_all] - problem.robot.stance_q[7:]
        return float(problem.w_q * np.sum(posture**2) + problem.w_a * np.sum(z[self.acc_joint_all] ** 2))

    def cost_gradient(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[:] = 0.0
        out[self.joint_all] = 2.0 * self.problem.w_q * (z[self.joint_all] - self.problem.robot.stance_q[7:])
        out[self.acc_joint_all] = 2.0 * self.problem.w_a * z[self.acc_joint_all]
        return out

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
