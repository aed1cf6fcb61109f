"""The direct transcription of a :class:`~lietraj.problem.Problem`: the loop over the constraint kinds.

A :class:`Transcription` is built from a problem and a registry of kinds
(:data:`lietraj.constraints.KINDS`):

* the frozen :class:`~lietraj.layout.Layout` (variable and row layout, index maps);
* each kind's blocks, declared once on one :class:`~lietraj.assembly.SparsePattern`
  and frozen (no duplicate, no empty row), with the constant blocks' values
  written once into the Jacobian's data array;
* a :class:`~lietraj.workspace.Workspace` for the evaluations.

An evaluation runs the workspace's Pinocchio passes (the state at z; the
inverse dynamics, or its derivatives and the point Jacobians), then each kind
writes its rows or its Jacobian entries for all nodes at once. Every
Pinocchio derivative is w.r.t. the local tangent q (+) dq; the base columns
are chained to the representation's coordinates by the tangent maps. The
Jacobian keeps the state of the constraint evaluation at the same point, where
Ipopt asks for it. Nothing here depends on the order of calls: a constructed
transcription evaluates anything.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .assembly import SparsePattern
from .constraints import KINDS, Constraint
from .constraints.force_rate import free_intervals, leaving_pairs
from .layout import Layout, RowLabel
from .phases import node_steps
from .problem import Problem
from .timing import NO_TIMER, NoTimer
from .workspace import Workspace


class Transcription:
    """Layout, bounds, Jacobian pattern and evaluation of one problem (the layout in ``layout``)."""

    def __init__(self, problem: Problem, timer: NoTimer | None = None, kinds: Sequence[type[Constraint]] = KINDS):
        self.problem = problem
        self.layout = layout = Layout(problem, kinds)
        self.n_variables, self.n_constraints = layout.n_variables, layout.n_constraints
        self.constraint_lower, self.constraint_upper = layout.constraint_lower, layout.constraint_upper
        self.row_labels = layout.row_labels
        self.pattern = pattern = SparsePattern(layout.n_constraints, layout.n_variables)
        self.kinds = [kind(layout, layout.rows[kind.name], pattern) for kind in kinds if layout.rows[kind.name].size]
        pattern.freeze()
        self.jacobian_values = pattern.new_data()
        self.node_weights = (problem.node_steps / problem.h)[:, None]  # the cost's weight of each node (nominal steps)
        self.workspace = Workspace(layout)
        self.timer = timer or NO_TIMER
        self._chunk_writers = [kind.jacobian_chunk for kind in self.kinds if kind.jacobian_chunk is not None]
        self._fills = [kind for kind in self.kinds if type(kind).jacobian is not Constraint.jacobian]  # not all constant

    # ------------------------------------------------------------------ evaluation
    def _update(self, z: np.ndarray, callback: str) -> None:
        """The workspace's state at z (configurations, kinematics, wrenches), unless it holds it already."""
        ws, timer = self.workspace, self.timer
        if not ws.holds(z):
            ws.configure(z)
            timer.lap(callback, "configure")
            ws.kinematics(z)
            timer.lap(callback, "kinematics")

    def constraints(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the constraint vector (m,) at z into ``out``."""
        ws, timer = self.workspace, self.timer
        timer.start()
        self._update(z, "constraints")
        ws.torques(z)
        timer.lap("constraints", "dynamics")
        for kind in self.kinds:
            kind.value(ws, z, out)
            timer.lap("constraints", kind.section)
        return out

    def jacobian(self, z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The Jacobian's data array (nnz,) at z, in the order of ``pattern``'s entries: written into ``out``
        (an array from :meth:`new_jacobian_data`: the constant entries are not written again), by default
        into the transcription's own ``jacobian_values``."""
        data = self.jacobian_values if out is None else out
        ws, timer = self.workspace, self.timer
        timer.start()
        ws.tangents(z)
        timer.lap("jacobian", "configure")
        self._update(z, "jacobian")

        def write_chunk(first: int, count: int) -> None:
            for write in self._chunk_writers:
                write(ws, data, first, count)

        ws.derivatives(z, write_chunk)
        timer.lap("jacobian", "dynamics")
        ws.point_jacobians()
        timer.lap("jacobian", "kinematics")
        for kind in self._fills:
            kind.jacobian(ws, z, data)
            timer.lap("jacobian", kind.section)
        return data

    def new_jacobian_data(self) -> np.ndarray:
        """A fresh data array for :meth:`jacobian`, holding the constant entries."""
        return self.pattern.new_data()

    # ------------------------------------------------------------------ bounds and cost
    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the decision vector: limits, boundaries, terrain, force edges."""
        problem, lay, model = self.problem, self.layout, self.layout.model
        low = np.full(self.n_variables, -np.inf)
        high = np.full(self.n_variables, np.inf)
        last = lay.n_nodes - 1
        low[lay.joint_idx] = model.lowerPositionLimit[7:]
        high[lay.joint_idx] = model.upperPositionLimit[7:]
        low[lay.vel_idx[:, 6:]] = -problem.limit_share * model.velocityLimit[6:]
        high[lay.vel_idx[:, 6:]] = problem.limit_share * model.velocityLimit[6:]
        low[lay.force_cols[:, 2]] = 0.0
        if problem.terrain.flat:  # elsewhere the surface rows hold the contact points on it
            held = lay.pos_cols[~lay.height_implied, 2]  # the others' heights follow (Layout._contact_roles)
            low[held] = high[held] = 0.0
        if problem.force_rate is not None:  # a fixed step's (the free steps': rows, ForceRatePerSecond)
            leaving = leaving_pairs(lay) & ~free_intervals(lay)[np.minimum(lay.pair_node, last - 1)]
            cols, rate = lay.force_cols[leaving], problem.force_rate_bounds[lay.pair_node[leaving], None]
            low[cols] = np.maximum(low[cols], -rate)
            high[cols] = rate
        for k, q in ((0, problem.start_q), (last, problem.target_q)):
            low[lay.joint_idx[k]] = high[lay.joint_idx[k]] = q[7:]
            low[lay.vel_idx[k]] = high[lay.vel_idx[k]] = 0.0
        low[lay.acc_idx[last]] = high[lay.acc_idx[last]] = 0.0
        low[lay.step_idx], high[lay.step_idx] = problem.free_step_bounds.T
        return low, high

    def steps(self, z: np.ndarray) -> np.ndarray:
        """(N,) the intervals' steps at z (the problem's, where no phase's duration is a decision)."""
        return self.problem.steps_at(z[self.layout.step_idx]) if len(self.layout.step_idx) else self.problem.steps

    def _node_costs(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N+1, 1) each node's weight c_k at z and (N+1,) its cost before weighing."""
        problem, lay = self.problem, self.layout
        weights = (node_steps(self.steps(z)) / problem.h)[:, None] if len(lay.step_idx) else self.node_weights
        posture = z[lay.joint_idx] - problem.robot.stance_q[7:]
        return weights, problem.costs.w_q * np.sum(posture**2, axis=1) + problem.costs.w_a * np.sum(z[lay.acc_idx[:, 6:]] ** 2, axis=1)

    def cost(self, z: np.ndarray) -> float:
        """sum_k c_k (w_q |s_k - s_stance|^2 + w_a |a_joints,k|^2), c_k = node k's time over h
        (:attr:`~lietraj.problem.Problem.node_steps` / h: 1 where every step is h), so that a phase's
        finer step does not weigh it more (and a free phase's nodes weigh what they last)."""
        problem, lay = self.problem, self.layout
        if len(lay.step_idx):
            weights, costs = self._node_costs(z)
            return float(np.sum(weights[:, 0] * costs))
        posture = z[lay.joint_idx] - problem.robot.stance_q[7:]
        return float(problem.costs.w_q * np.sum(self.node_weights * posture**2)
                     + problem.costs.w_a * np.sum(self.node_weights * z[lay.acc_idx[:, 6:]] ** 2))

    def cost_gradient(self, z: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the cost's gradient (n,) at z into ``out``."""
        problem, lay = self.problem, self.layout
        weights, costs = self._node_costs(z)
        out[:] = 0.0
        out[lay.joint_idx] = 2.0 * problem.costs.w_q * weights * (z[lay.joint_idx] - problem.robot.stance_q[7:])
        out[lay.acc_idx[:, 6:]] = 2.0 * problem.costs.w_a * weights * z[lay.acc_idx[:, 6:]]
        out[lay.step_idx] = costs @ node_steps(problem.step_sensitivity) / problem.h
        return out

    # ------------------------------------------------------------------ trajectory and inspection
    def trajectory(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Pinocchio-format trajectory of z: q, v, a (N+1, nq / nv), tau (N+1, nj), forces and positions
        (N+1, P, 3) of the robot's contact points (clearance points left out)."""
        ws, lay = self.workspace, self.layout
        self._update(z, "trajectory")
        ws.torques(z)
        forces = np.zeros((lay.n_nodes, len(lay.points), 3))
        forces[lay.pair_node, lay.pair_point] = z[lay.force_cols]
        contact = slice(0, lay.n_contact_points)
        return dict(q=ws.q.copy(), v=z[lay.vel_idx], a=z[lay.acc_idx], tau=ws.tau[:, 6:].copy(),
                    forces=forces[:, contact], positions=ws.point_pos[:, contact].copy())

    def rows_of(self, kind: str, node: int | None = None) -> list[RowLabel]:
        """Labels of the rows of one constraint kind (optionally at one node)."""
        return self.layout.rows_of(kind, node)

    def label_of_row(self, row: int) -> RowLabel:
        """The label holding constraint row ``row``."""
        return self.layout.label_of_row(row)

    def most_violated(self, z: np.ndarray, count: int = 10) -> list[tuple[float, RowLabel, int]]:
        """The ``count`` most violated constraint rows at z, worst first: (violation, label, row)."""
        g = self.constraints(z, np.zeros(self.n_constraints))
        violation = np.maximum(self.constraint_lower - g, g - self.constraint_upper).clip(min=0.0)
        worst = np.argsort(violation, kind="stable")[::-1][:count]
        return [(float(violation[r]), self.label_of_row(int(r)), int(r)) for r in worst if violation[r] > 0]


def format_violations(worst: list[tuple[float, RowLabel, int]]) -> str:
    """Lines "violation  kind[i]  node  point  row" of :meth:`Transcription.most_violated`'s rows (i: the
    row within its label's rows, e.g. the dof of a dynamics row)."""
    if not worst:
        return "no constraint row is violated"
    lines = [f"{'violation':>10}  {'kind':<26} {'node':>4}  {'point':<24} row"]
    for violation, label, row in worst:
        kind = f"{label.kind}[{row - label.start}]"
        lines.append(f"{violation:10.3e}  {kind:<26} {label.node:4d}  {label.point or '-':<24} {row}")
    return "\n".join(lines)
