"""The transcription's analytic Jacobians against central finite differences, kind by kind (every kind
of the registry lietraj.constraints.KINDS), for every registered representation on the small built-in
robot and the three study robots, at random states drawn by hypothesis; the assembled pattern
(complete, no duplicates, no empty rows); cost gradient; layout inspection.

Bound: relative error max|A - N| / max(1, max|N|) <= 1e-6 per constraint kind
(tests/fd.py), with central differences of step 1e-6.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from fd import assert_jacobian_close, jacobian_fd
from hypothesis import given, settings
from hypothesis import strategies as st

from lietraj import Phase, build_problem, load_robot
from lietraj.assembly import SparsePattern
from lietraj.constraints import KINDS, LABELS
from lietraj.layout import Layout, Rows
from lietraj.problem import FORCE_BOUND_FORMS
from lietraj.representations import REPRESENTATIONS
from lietraj.transcription import Transcription, format_violations
from lietraj.warmstart import initial_guess

ROBOTS = ("tiny", "go2", "g1", "talos")


@functools.cache
def robot(name):
    return load_robot(name)


def small_problem(robot_name: str, representation: str):
    """Four nodes that hold every constraint kind: all contacts, one group, flight, all contacts; with
    the whole-body clearance, so the clearance rows hold free contact points and joint origins."""
    r = robot(robot_name)
    groups = tuple(r.contact_groups)
    phases = [Phase(groups, 0.05), Phase(groups[:1], 0.05), Phase((), 0.05)]
    return build_problem(r, representation, 0.05, phases, (0.1, 0.0, 0.0), force_rate=100.0, w_q=0.3, w_a=0.2,
                         body_clearance=True)


@functools.cache
def small_transcription(robot_name: str, representation: str) -> Transcription:
    return Transcription(small_problem(robot_name, representation))


def random_pose(rng: np.random.Generator, spread: float) -> pin.SE3:
    """exp6 of N(0, spread^2) with the rotation angle capped at 1.2 rad: the pose differences of the
    boundary and integration rows (at most 2.4 rad) then stay away from angle pi, where Pinocchio's log3 has round-off
    of ~1e-15 / (pi - angle)^2 that central differences divide by their step (tests/test_representations.py
    covers angles near pi with a step adapted to that)."""
    xi = rng.normal(scale=spread, size=6)
    angle = np.linalg.norm(xi[3:])
    if angle > 1.2:
        xi[3:] *= 1.2 / angle
    return pin.exp6(xi)


def random_state(t: Transcription, seed: int, spread: float) -> np.ndarray:
    """A decision vector with joints near stance (+- spread), random base pose, twists, forces."""
    rng = np.random.default_rng(seed)
    lay = t.layout
    z = rng.normal(scale=spread, size=t.n_variables)
    stance = t.problem.robot.stance_q[7:]
    low, high = lay.model.lowerPositionLimit[7:], lay.model.upperPositionLimit[7:]
    for k in range(t.problem.n_nodes):
        z[lay.joint_idx[k]] = np.clip(stance + spread * rng.normal(size=lay.nj), low, high)
        z[lay.base_idx[k]] = lay.rep.from_pose(random_pose(rng, spread / 2))
        if lay.nx == 7:
            z[lay.base_idx[k]][3:] *= rng.uniform(0.5, 2.0)
        for index in lay.force_idx[k].values():
            z[index] = rng.normal(scale=100.0, size=3)
    return z


def rows_of_label(t: Transcription, label: str) -> np.ndarray:
    return np.concatenate([np.arange(row.start, row.stop) for row in t.rows_of(label)])


def fd_jacobian(t: Transcription, z: np.ndarray) -> np.ndarray:
    return jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints)), z, eps=1e-6)


@functools.cache
def tiny_jacobians(representation: str):
    """(transcription, analytic, finite-difference) Jacobians of the tiny robot's small problem at one state."""
    t = Transcription(small_problem("tiny", representation))
    z = random_state(t, 11, 0.3)
    return t, t.pattern.csr(t.jacobian(z)).toarray(), fd_jacobian(t, z)


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("kind", KINDS, ids=lambda kind: kind.name)
def test_each_kind_on_the_tiny_robot(kind, representation):
    """Each registered kind on the small built-in robot (milliseconds): its rows exist, its Jacobian
    matches central differences, and differences are zero outside its declared pattern."""
    t, analytic, numeric = tiny_jacobians(representation)
    declared = t.pattern.csr(np.ones(t.pattern.nnz)).toarray() > 0
    for label in kind.label_kinds():
        rows = rows_of_label(t, label)
        assert_jacobian_close(analytic[rows], numeric[rows], rtol=1e-6)
        assert np.abs(numeric[rows][~declared[rows]]).max(initial=0.0) < 1e-6


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.05, 0.3, 1.0]))
def test_every_constraint_block_matches_finite_differences(robot_name, representation, seed, spread):
    """Each constraint kind's rows of the assembled sparse Jacobian equal central differences of g."""
    t = small_transcription(robot_name, representation)
    z = random_state(t, seed, spread)
    analytic = t.pattern.csr(t.jacobian(z)).toarray()
    numeric = fd_jacobian(t, z)
    for label in LABELS:
        try:
            assert_jacobian_close(analytic[rows_of_label(t, label)], numeric[rows_of_label(t, label)], rtol=1e-6)
        except AssertionError as error:
            raise AssertionError(f"{label} ({robot_name}, {representation}): {error}") from None
    assert set(LABELS) == {label.kind for label in t.row_labels}


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_pattern_is_complete_unique_and_has_no_empty_row(robot_name, representation):
    """Finite differences are zero outside the declared pattern; no duplicates; every row has an entry."""
    t = small_transcription(robot_name, representation)
    pattern = t.pattern
    z = random_state(t, 7, 0.3)
    data = t.jacobian(z)
    numeric = fd_jacobian(t, z)
    declared = pattern.csr(np.ones(pattern.nnz)).toarray() > 0
    assert np.abs(numeric[~declared]).max() < 1e-6
    keys = pattern.rows.astype(np.int64) * pattern.shape[1] + pattern.cols
    assert np.unique(keys).size == keys.size, "an entry is declared twice"
    assert np.all(np.diff(pattern.indptr) > 0), "a row is empty"
    matrix = pattern.csr(data)
    assert matrix.has_canonical_format and matrix.nnz == pattern.nnz
    assert pattern.nnz < 0.2 * t.n_variables * t.n_constraints


def test_pattern_rejects_duplicates_and_empty_rows():
    pattern = SparsePattern(2, 2)
    pattern.add(np.array([0]), np.array([0, 1]))
    pattern.add(np.array([0, 1]), np.array([1]))
    with pytest.raises(AssertionError, match="declared twice"):
        pattern.freeze()
    pattern = SparsePattern(3, 2)
    pattern.add(np.array([0, 2]), np.array([0]))
    with pytest.raises(AssertionError, match="empty"):
        pattern.freeze()


@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_cost_gradient_matches_finite_differences(robot_name, seed):
    t = small_transcription(robot_name, "se3")
    z = random_state(t, seed, 0.3)
    gradient = t.cost_gradient(z, np.zeros(t.n_variables))
    assert_jacobian_close(gradient[None, :], jacobian_fd(lambda y: np.array([t.cost(y)]), z), rtol=1e-6)
    assert t.cost(z) > 0


def test_layout_is_inspectable():
    """Rows can be found by kind and node, and a row maps back to its label."""
    t = small_transcription("go2", "se3")
    friction = t.rows_of("friction", node=0)
    assert len(friction) == 4 and all(label.stop - label.start == 4 for label in friction)
    label = friction[2]
    assert t.label_of_row(label.start + 1) == label
    assert t.rows_of("clearance", node=2)  # the flight node has clearance rows for every point


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_body_clearance_covers_every_joint_origin(robot_name):
    """With body clearance every joint origin gets a clearance row at every node; the trajectory still
    reports the robot's contact points only."""
    t = small_transcription(robot_name, "se3")
    joints = t.layout.model.njoints - 1
    for node in range(t.layout.n_nodes):
        points = {label.point for label in t.rows_of("clearance", node=node)}
        assert sum(p.endswith("_origin") for p in points) == joints
    traj = t.trajectory(random_state(t, 0, 0.1))
    assert traj["positions"].shape[1] == traj["forces"].shape[1] == len(t.problem.robot.contact_points)


def test_contact_wrenches_do_not_leak_between_evaluations():
    """Each evaluation sets only the wrenches that change from node to node; the values must not depend
    on what an earlier evaluation (or one stopped midway, which leaves any wrench behind) left set.
    The hands carry forces in the middle phase only, so their wrenches are cleared nowhere else."""
    r = robot("talos")
    feet = ("left_foot", "right_foot")
    phases = [Phase(feet, 0.05), Phase(tuple(r.contact_groups), 0.05), Phase(feet, 0.05)]
    problem = build_problem(r, "se3", 0.05, phases, (0.0, 0.0, 0.0))
    t = Transcription(problem)
    z1, z2 = random_state(t, 1, 0.3), random_state(t, 2, 0.3)
    fresh = Transcription(problem).constraints(z2, np.zeros(t.n_constraints))
    t.constraints(z1, np.zeros(t.n_constraints))
    np.testing.assert_array_equal(t.constraints(z2, np.zeros(t.n_constraints)), fresh)
    for _, joint in t.layout.force_slots:  # as if a pass had stopped at a node where the hands push
        t.workspace.fext[joint].vector = np.full(6, 1e3)
    t.workspace.fext_holds_last_node = False
    np.testing.assert_array_equal(t.constraints(z2, np.zeros(t.n_constraints)), fresh)


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
def test_jacobian_reuses_the_constraints_state_only_at_the_same_point(representation):
    """The Jacobian takes the configurations, placements, wrenches (and the base integration's value
    pass) of the constraint evaluation at the same point, and computes its own anywhere else (also when
    the caller changed the same array in place): each time the Jacobian of a fresh transcription, which
    evaluates it with no call before (no call-order dependency)."""
    t = small_transcription("g1", representation)
    data = t.new_jacobian_data()

    def fresh_jacobian(z):
        return Transcription(t.problem).jacobian(z)

    z = random_state(t, 3, 0.3)
    for before in (z, random_state(t, 4, 0.3)):
        t.constraints(before, np.zeros(t.n_constraints))
        np.testing.assert_array_equal(t.jacobian(z, data.copy()), fresh_jacobian(z))
    t.constraints(z, np.zeros(t.n_constraints))
    z[t.layout.joint_idx[2]] += 0.05
    z[t.layout.vel_idx[1, 3:6]] += 0.5  # and a base twist, which the integration's value pass depends on
    np.testing.assert_array_equal(t.jacobian(z, data.copy()), fresh_jacobian(z))


def test_jacobian_is_the_same_whatever_the_chunk_of_nodes(monkeypatch):
    """The RNEA derivatives go into the Jacobian a run of nodes at a time (sized to stay in the cache):
    node by node, two at a time and all at once give the same entries."""
    import lietraj.workspace as workspace

    problem = small_transcription("talos", "quat3").problem
    z = random_state(small_transcription("talos", "quat3"), 5, 0.3)
    jacobians = []
    for nodes in (1, 2, problem.n_nodes):
        size = 3 * problem.robot.model.nv ** 2 * 8
        monkeypatch.setattr(workspace, "CHUNK_BYTES", nodes * size)
        t = Transcription(problem)
        assert t.workspace.chunk == nodes
        jacobians.append(t.jacobian(z).copy())
    np.testing.assert_array_equal(jacobians[0], jacobians[2])
    np.testing.assert_array_equal(jacobians[1], jacobians[2])


@pytest.mark.parametrize("form", FORCE_BOUND_FORMS)
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-2, 1.0, 300.0]))
def test_force_bound_forms_match_finite_differences_and_bound_the_same_set(robot_name, form, seed, scale):
    """Each form's force-bound rows: Jacobian against central differences (forces from near zero to
    beyond the limit), and row <= upper exactly when |f| <= 1.5 m g."""
    r = robot(robot_name)
    groups = tuple(r.contact_groups)
    problem = build_problem(r, "se3", 0.05, [Phase(groups, 0.05)], force_bound=form)
    t = Transcription(problem)
    force_cols = t.layout.force_cols
    z = random_state(t, seed, 0.3)
    z[force_cols] = np.random.default_rng(seed).normal(scale=scale, size=force_cols.shape)
    rows = rows_of_label(t, "force_norm")
    analytic = t.pattern.csr(t.jacobian(z)).toarray()[rows]
    numeric = jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints))[rows], z, eps=1e-6)
    assert_jacobian_close(analytic, numeric, rtol=1e-6)
    g = t.constraints(z, np.zeros(t.n_constraints))[rows]
    norms = np.linalg.norm(z[force_cols], axis=1)
    for factor in (0.999, 1.001):  # the same set: inside just below the limit, outside just beyond it
        z[force_cols] *= (factor * problem.force_limit / norms)[:, None]
        g = t.constraints(z, np.zeros(t.n_constraints))[rows]
        assert np.all((g <= t.constraint_upper[rows]) == (factor < 1))
        z[force_cols] *= (norms / (factor * problem.force_limit))[:, None]


def test_force_bound_form_is_validated():
    r = robot("go2")
    with pytest.raises(ValueError, match="force_bound must be one of"):
        build_problem(r, "se3", 0.05, [Phase(tuple(r.contact_groups), 0.05)], force_bound="cubic")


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
