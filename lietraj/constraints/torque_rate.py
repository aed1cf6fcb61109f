"""Torque rate: each joint torque changes by at most D per second between nodes, -D h_k <= tau_{k+1} - tau_k
<= D h_k per interval k (nj rows), D = ``torque_rate`` effortLimit (N m/s, each joint its own; only if the
problem bounds the rate). Where interval k's step is a decision the rows are per second instead,
(tau_{k+1} - tau_k) / h_k within +-D, as the force rate's (:mod:`.force_rate`).

The torques are no decision variables: tau_k is the joint part of node k's dynamics rows
(:mod:`.dynamics`), so these rows are the difference of two nodes' dynamics rows, and their Jacobian is
the difference of those rows' entries: every block of them (the base's, chained through the
representation's tangent map, the joints', velocities', accelerations', forces', the average dynamics'
v_{k+1} and step columns), read from the Jacobian's data array once the dynamics has written it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..assembly import SparsePattern
from ..layout import Layout, Rows
from ..workspace import Workspace
from .base import Constraint, no_rows
from .force_rate import free_intervals


class TorqueRate(Constraint):
    """-D h_k <= tau_{k+1} - tau_k <= D h_k per interval k (nj rows), D = torque_rate effortLimit (N m/s);
    (tau_{k+1} - tau_k) / h_k within +-D where h_k is a decision."""

    name = "torque_rate"
    section = "dynamics"

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        problem = layout.problem
        if problem.torque_rate is None:
            return no_rows(layout.nj)
        per_second = problem.torque_rate * layout.model.effortLimit[6:]
        span = np.where(free_intervals(layout), 1.0, problem.steps)[:, None] * per_second
        return Rows(np.arange(layout.n_nodes - 1), layout.nj, -span, span, place="interval")

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        if not layout.rows.get("dynamics", np.zeros(0)).size:
            raise ValueError("torque_rate rows are differences of the dynamics rows: the registry needs Dynamics before TorqueRate")
        n, nj = layout.n_variables, layout.nj
        joint_rows = layout.rows["dynamics"][:, 6:]  # (N+1, nj): tau_k
        position, row, col = pattern.declared_in_rows(joint_rows)
        slot = np.full(layout.n_constraints, -1)
        slot[joint_rows.ravel()] = np.arange(joint_rows.size)
        node, joint = np.divmod(slot[row], nj)
        later, earlier = node > 0, node < layout.n_nodes - 1  # tau_k enters interval k - 1's rows with +, interval k's with -
        target = np.concatenate([rows[node[later] - 1, joint[later]], rows[node[earlier], joint[earlier]]])
        source = np.concatenate([position[later], position[earlier]])
        sign = np.concatenate([np.ones(np.count_nonzero(later)), -np.ones(np.count_nonzero(earlier))])
        target_keys = target * n + np.concatenate([col[later], col[earlier]])
        self.free = free_intervals(layout)
        sensitivity = layout.problem.step_sensitivity
        self.step_interval, self.step = np.nonzero(sensitivity)  # a per-second row's own step column
        self.step_sensitivity = sensitivity[self.step_interval, self.step]
        step_keys = (rows[self.step_interval] * n + layout.step_idx[self.step][:, None]).ravel()
        keys, inverse = np.unique(np.concatenate([target_keys, step_keys]), return_inverse=True)
        entry_rows, entry_cols = np.divmod(keys, n)
        self.block = pattern.add(entry_rows[:, None], entry_cols[:, None])  # one 1 x 1 block per entry
        self.difference = sp.csr_matrix((sign, (inverse[: len(source)], source)), shape=(len(keys), int(source.max()) + 1))
        self.step_entries = inverse[len(source) :]
        interval_of_row = np.full(layout.n_constraints, -1)
        interval_of_row[rows] = np.arange(len(rows))[:, None]
        self.entry_interval = interval_of_row[entry_rows]

    def scale(self, ws: Workspace) -> np.ndarray:
        """(N,) each interval's rows' factor on tau_{k+1} - tau_k: 1, or 1 / h_k where h_k is a decision."""
        return np.where(self.free, 1.0 / ws.steps, 1.0)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        out[self.rows] = (ws.tau[1:, 6:] - ws.tau[:-1, 6:]) * self.scale(ws)[:, None]

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        values = (self.difference @ data[: self.difference.shape[1]]) * self.scale(ws)[self.entry_interval]
        if self.step_entries.size:  # d (change / h_k) / d h_k = -change / h_k^2 (ws.tau: the derivative pass's, at z)
            change = ws.tau[self.step_interval + 1, 6:] - ws.tau[self.step_interval, 6:]
            h = ws.steps[self.step_interval, None]
            values[self.step_entries] -= (change / h**2 * self.step_sensitivity[:, None]).ravel()
        self.block.write(data, values[:, None, None])
