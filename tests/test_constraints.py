"""Each constraint kind of the registry (lietraj.constraints.KINDS) on the small built-in robot, in
milliseconds: rows, Jacobian against central differences (relative 1e-6, tests/fd.py), pattern; a kind
added from outside the package; the frozen layout; the most violated rows.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from cases import TERRAINS, fd_jacobian, random_state, rows_of_label, small_problem, small_transcription
from fd import assert_jacobian_close

from lietraj.constraints import KINDS
from lietraj.layout import Layout, Rows
from lietraj.representations import REPRESENTATIONS
from lietraj.transcription import Transcription, format_violations
from lietraj.warmstart import initial_guess


@functools.cache
def tiny_jacobians(representation: str, terrain: str):
    """(transcription, analytic, finite-difference) Jacobians of the tiny robot's small problem at one state."""
    t = Transcription(small_problem("tiny", representation, terrain))
    z = random_state(t, 11, 0.3)
    return t, t.pattern.csr(t.jacobian(z)).toarray(), fd_jacobian(t, z)


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("kind", KINDS, ids=lambda kind: kind.name)
def test_each_kind_on_the_tiny_robot(kind, representation):
    """Each registered kind on the small built-in robot (milliseconds), on the terrain where it has rows
    (flat ground, or tests/cases.py's height map and blocks): its rows exist, its Jacobian matches central
    differences, and differences are zero outside its declared pattern."""
    terrain = next(name for name in TERRAINS if small_transcription("tiny", representation, name).rows_of(kind.label_kinds()[0]))
    t, analytic, numeric = tiny_jacobians(representation, terrain)
    declared = t.pattern.csr(np.ones(t.pattern.nnz)).toarray() > 0
    for label in kind.label_kinds():
        rows = rows_of_label(t, label)
        assert_jacobian_close(analytic[rows], numeric[rows], rtol=1e-6)
        assert np.abs(numeric[rows][~declared[rows]]).max(initial=0.0) < 1e-6


def test_layout_is_frozen():
    layout = small_transcription("tiny", "se3").layout
    with pytest.raises(AttributeError, match="frozen"):
        layout.n_nodes = 3
    with pytest.raises(ValueError, match="read-only"):
        layout.base_idx[0, 0] = 1


def test_most_violated_names_the_worst_rows_by_kind_node_and_point():
    """A contact position moved 1 km up from its point (more than any residual of the warm start; no other
    row reads its height): that pair's kinematics row is the worst, printed by kind, node and point."""
    t = Transcription(small_problem("tiny", "se3"))
    lay = t.layout
    z = initial_guess(lay)
    pair = 3
    z[lay.pos_cols[pair, 2]] += 1e3
    worst = t.most_violated(z, count=3)
    violation, label, row = worst[0]
    assert np.isclose(violation, 1e3) and label.kind == "kinematics" and row == label.start + 2
    assert (label.node, label.point) == (lay.pair_node[pair], lay.points[lay.pair_point[pair]])
    assert t.label_of_row(row) == label
    text = format_violations(worst)
    assert "kinematics" in text and label.point in text
    assert format_violations([]) == "no constraint row is violated"


def test_a_new_kind_is_one_class_and_one_registry_entry():
    """A kind defined outside the package (the base at least 0.1 m high at every node) joins the registry:
    its rows are laid out after each node's dynamics, its Jacobian matches finite differences, and the
    other kinds' rows are unchanged."""
    from lietraj.constraints import Constraint

    class BaseHeight(Constraint):
        name = "base_height"

        @classmethod
        def layout_rows(cls, layout: Layout) -> Rows:
            return Rows(np.arange(layout.n_nodes), 1, 0.1, np.inf, place="point", point=np.full(layout.n_nodes, -1))

        def __init__(self, layout, rows, pattern):
            super().__init__(layout, rows, pattern)
            self.block = pattern.add(rows, layout.base_idx)

        def value(self, ws, z, out):
            out[self.rows[:, 0]] = ws.q[:, 2]

        def jacobian(self, ws, z, data):  # d p_z / dx = (R T_lin)[2]: the linear tangent map turned to the world
            rotation = np.array([pose.rotation for pose in self.layout.rep.poses(z[self.layout.base_idx])])
            self.block.write(data, rotation[:, 2:3, :] @ ws.tangent[:, :3, :])

    problem = small_problem("tiny", "quat2")
    t = Transcription(problem, kinds=KINDS + (BaseHeight,))
    plain = Transcription(problem)
    z = random_state(t, 2, 0.3)
    rows = rows_of_label(t, "base_height")
    assert len(rows) == problem.n_nodes and t.label_of_row(rows[0]).node == 0
    analytic = t.pattern.csr(t.jacobian(z)).toarray()
    assert_jacobian_close(analytic[rows], fd_jacobian(t, z)[rows], rtol=1e-6)
    others = np.setdiff1d(np.arange(t.n_constraints), rows)
    np.testing.assert_array_equal(t.constraints(z, np.zeros(t.n_constraints))[others], plain.constraints(z, np.zeros(plain.n_constraints)))


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
def test_upside_down_row_is_the_base_up_axis_height(representation):
    """The row is R_zz of the base at the phase's middle node, read from the configuration, bounded above by 0."""
    import pinocchio as pin

    t = small_transcription("tiny", representation)
    z = random_state(t, 5, 0.8)
    (node,) = t.problem.upside_down_nodes
    rows = rows_of_label(t, "upside_down")
    q = t.problem.representation.configs(z[t.layout.base_idx[[node]]])[0]
    assert np.isclose(t.constraints(z, np.zeros(t.n_constraints))[rows][0], pin.XYZQUATToSE3(q).rotation[2, 2])
    assert t.constraint_upper[rows][0] == 0.0 and t.constraint_lower[rows][0] == -np.inf


def test_torque_rate_rows_are_the_torque_change_within_the_rate_per_second():
    """The rows are tau_{k+1} - tau_k (the joint part of two nodes' dynamics rows) within +-torque_rate
    effortLimit h_k over a fixed step, and (tau_{k+1} - tau_k) / h_k within +-torque_rate effortLimit where
    the step is a decision (the small problem has both); a problem without the key has none."""
    t = small_transcription("go2", "se3")
    z = random_state(t, 4, 0.3)
    g = t.constraints(z, np.zeros(t.n_constraints))
    tau, rows = g[t.layout.rows["dynamics"][:, 6:]], t.layout.rows["torque_rate"]
    free = np.any(t.problem.step_sensitivity != 0, axis=1)
    assert free.any() and not free.all()
    np.testing.assert_allclose(g[rows], np.diff(tau, axis=0) / np.where(free, t.steps(z), 1.0)[:, None], rtol=1e-12)
    per_second = t.problem.torque_rate * t.layout.model.effortLimit[6:]
    np.testing.assert_allclose(t.constraint_upper[rows], np.where(free, 1.0, t.problem.steps)[:, None] * per_second, rtol=1e-15)
    np.testing.assert_array_equal(t.constraint_lower[rows], -t.constraint_upper[rows])
    assert not Transcription(dataclasses.replace(t.problem, torque_rate=None)).rows_of("torque_rate")
