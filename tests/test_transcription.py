"""The transcription's analytic Jacobians against central finite differences, kind by kind (every row
label of the registry lietraj.constraints.KINDS), for every registered representation on the small
built-in robot and the three study robots, on flat ground and on terrain (tests/cases.py: a height map
and blocks, so that the terrain kinds' rows exist), at random states drawn by hypothesis; the assembled pattern
(complete, no duplicates, no empty rows); cost gradient; reuse of the kept state; force-bound forms.
Each kind alone on the small robot: tests/test_constraints.py.

Bound: relative error max|A - N| / max(1, max|N|) <= 1e-6 per constraint kind
(tests/fd.py), with central differences of step 1e-6.
"""

from __future__ import annotations


import numpy as np
import pinocchio as pin
import pytest
from cases import ROBOTS, TERRAINS, fd_jacobian, random_state, rest_problem, robot, rows_of_label, small_problem, small_transcription, trapezoid_problem
from fd import assert_jacobian_close, jacobian_fd
from hypothesis import given, settings
from hypothesis import strategies as st

from lietraj import Formulation, Phase, build_problem
from lietraj.assembly import SparsePattern
from lietraj.constraints import LABELS
from lietraj.formulation import TOUCH_DOWN_SPEED
from lietraj.problem import FORCE_BOUND_FORMS
from lietraj.representations import REPRESENTATIONS
from lietraj.transcription import Transcription


@pytest.mark.parametrize("terrain", TERRAINS)
@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.05, 0.3, 1.0]))
def test_every_constraint_block_matches_finite_differences(robot_name, representation, terrain, seed, spread):
    """Each constraint kind's rows of the assembled sparse Jacobian equal central differences of g."""
    t = small_transcription(robot_name, representation, terrain)
    z = random_state(t, seed, spread)
    analytic = t.pattern.csr(t.jacobian(z)).toarray()
    numeric = fd_jacobian(t, z)
    present = {label.kind for label in t.row_labels}
    for label in present:
        try:
            assert_jacobian_close(analytic[rows_of_label(t, label)], numeric[rows_of_label(t, label)], rtol=1e-6)
        except AssertionError as error:
            raise AssertionError(f"{label} ({robot_name}, {representation}, {terrain}): {error}") from None


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.05, 0.3]))
def test_rest_rows_at_take_off_and_touch_down_match_finite_differences(robot_name, representation, seed, spread):
    """A hop leaving and meeting the ground at rest: its rest_slip rows (a take-off's and a touch-down's) and its
    clearance rows equal central differences; the clearance rows next to the flight are bounded above by 0."""
    t = Transcription(rest_problem(robot_name, representation))
    z = random_state(t, seed, spread)
    analytic, numeric = t.pattern.csr(t.jacobian(z)).toarray(), fd_jacobian(t, z)
    for label in ("rest_slip", "clearance"):
        rows = rows_of_label(t, label)
        assert_jacobian_close(analytic[rows], numeric[rows], rtol=1e-6)
    slips = t.rows_of("rest_slip")
    points = len(t.layout.points)
    assert len(slips) == 2 * points and {row.node for row in slips} == {0, 2}  # each point: take-off 0 -> 1, touch-down 2 -> 3
    upper = t.constraint_upper[rows_of_label(t, "clearance")]
    assert np.count_nonzero(upper == 0.0) == 2 * points


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_a_slow_touch_down_bounds_the_rest_rows_by_its_speed_over_the_last_interval(robot_name):
    """touch_down = "slow": the same rows as at_rest (so the same derivatives), a touch-down's rest_slip rows and
    the clearance rows at the last node before it bounded by +-TOUCH_DOWN_SPEED times that 0.025 s interval instead
    of 0; the take-off's stay at 0."""
    at_rest = Transcription(rest_problem(robot_name, "se3"))
    slow = Transcription(rest_problem(robot_name, "se3").with_formulation(touch_down="slow"))
    assert at_rest.row_labels == slow.row_labels
    bound = TOUCH_DOWN_SPEED * 0.025
    for row in slow.rows_of("rest_slip"):
        rows = slice(row.start, row.stop)
        expected = bound if row.node == 2 else 0.0  # the touch-down's, from its last node in the air (2 -> 3)
        assert np.all(slow.constraint_upper[rows] == expected) and np.all(slow.constraint_lower[rows] == -expected)
        assert np.all(at_rest.constraint_upper[rows] == 0.0)
    for row in slow.rows_of("clearance"):
        expected = bound if row.node == 2 else 0.0 if row.node == 1 else np.inf
        assert slow.constraint_upper[row.start] == expected, row


def test_every_label_has_rows_on_flat_ground_or_on_terrain():
    """The two terrains of the derivative tests hold every kind of the registry between them: the terrain
    kinds replace the flat-ground friction, clearance (and contact-height bound) and nothing else."""
    kinds = {terrain: {label.kind for label in small_transcription("tiny", "se3", terrain).row_labels} for terrain in TERRAINS}
    assert kinds["flat"] | kinds["terrain"] == set(LABELS)
    assert kinds["flat"] - kinds["terrain"] == {"friction", "clearance"}
    assert kinds["terrain"] - kinds["flat"] == {"surface", "surface_level", "surface_friction", "surface_clearance"}


@pytest.mark.parametrize("terrain", TERRAINS)
@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_pattern_is_complete_unique_and_has_no_empty_row(robot_name, representation, terrain):
    """Finite differences are zero outside the declared pattern; no duplicates; every row has an entry."""
    t = small_transcription(robot_name, representation, terrain)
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
    problem = build_problem(r, "se3", phases, h=0.05)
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
    problem = build_problem(r, "se3", [Phase(groups, 0.05)], h=0.05, formulation=Formulation(force_bound=form))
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
        build_problem(r, "se3", [Phase(tuple(r.contact_groups), 0.05)], h=0.05, formulation=Formulation(force_bound="cubic"))


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_average_dynamics_match_finite_differences(robot_name, representation, seed):
    """With dynamics = average, node k's rows are (h_{k-1} RNEA(q_k, v_k, a_k) + h_k RNEA(q_k, v_{k+1}, a_k))
    / (h_{k-1} + h_k) minus the contact forces, and their Jacobian (the v_{k+1} block included) matches
    central differences."""
    problem = small_problem(robot_name, representation).with_formulation(dynamics="average")
    t = Transcription(problem)
    z = random_state(t, seed, 0.3)
    rows = rows_of_label(t, "dynamics")
    analytic = t.pattern.csr(t.jacobian(z)).toarray()[rows]
    numeric = jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints))[rows], z, eps=1e-6)
    assert_jacobian_close(analytic, numeric, rtol=1e-6)
    flight = problem.n_nodes - 2  # the small problem's flight node: no contact force in its rows
    assert not problem.schedule[flight]
    lay, v = t.layout, z[t.layout.vel_idx]

    def rnea(velocity):
        return pin.rnea(lay.model, lay.model.createData(), t.workspace.q[flight], velocity, z[lay.acc_idx[flight]])

    before, after = t.steps(z)[flight - 1], t.steps(z)[flight]  # at z: the small problem's last durations are decisions
    assert before != after  # the weights differ from 1/2
    start = t.rows_of("dynamics", node=flight)[0].start
    np.testing.assert_allclose(t.constraints(z, np.zeros(t.n_constraints))[start : start + lay.nv],
                               (before * rnea(v[flight]) + after * rnea(v[flight + 1])) / (before + after),
                               rtol=1e-12, atol=1e-9)


def test_average_jacobian_is_the_same_whatever_the_chunk_of_nodes(monkeypatch):
    """The v_{k+1} block is written a run of nodes at a time too (the last node has none)."""
    import lietraj.workspace as workspace

    problem = small_problem("go2", "se3").with_formulation(dynamics="average")
    z = random_state(Transcription(problem), 6, 0.3)
    size = 3 * problem.robot.model.nv ** 2 * 8
    jacobians = []
    for nodes in (1, 3, problem.n_nodes):
        monkeypatch.setattr(workspace, "CHUNK_BYTES", nodes * size)
        jacobians.append(Transcription(problem).jacobian(z).copy())
    np.testing.assert_array_equal(jacobians[0], jacobians[2])
    np.testing.assert_array_equal(jacobians[1], jacobians[2])


def test_dynamics_form_is_validated():
    r = robot("go2")
    with pytest.raises(ValueError, match="dynamics must be one of"):
        build_problem(r, "se3", [Phase(tuple(r.contact_groups), 0.05)], h=0.05, formulation=Formulation(dynamics="rk4"))


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=2, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.05, 0.3, 1.0]))
def test_trapezoid_integration_matches_finite_differences(robot_name, representation, seed, spread):
    """With integration = trapezoid (and the node dynamics), every kind's rows match central differences
    (the integrations' blocks on both ends' rates and on the free durations), and the integration rows
    are the trapezoidal rule over each interval's step at z: v_{k+1} - v_k - h_k (a_k + a_{k+1}) / 2,
    x_{k+1} (-) (x_k (+) h_k (V_k + V_{k+1}) / 2), s_{k+1} - s_k - h_k (v_k + v_{k+1})_joints / 2."""
    t = Transcription(trapezoid_problem(robot_name, representation))
    z = random_state(t, seed, spread)
    analytic = t.pattern.csr(t.jacobian(z)).toarray()
    numeric = fd_jacobian(t, z)
    for label in {label.kind for label in t.row_labels}:
        try:
            assert_jacobian_close(analytic[rows_of_label(t, label)], numeric[rows_of_label(t, label)], rtol=1e-6)
        except AssertionError as error:
            raise AssertionError(f"{label} ({robot_name}, {representation}, trapezoid): {error}") from None
    g, lay, h = t.constraints(z, np.zeros(t.n_constraints)), t.layout, t.steps(z)[:, None]
    assert len(set(h[:, 0])) > 2  # unequal steps, two of them decisions
    v, a, x, s = (z[cols] for cols in (lay.vel_idx, lay.acc_idx, lay.base_idx, lay.joint_idx))
    residual = lay.rep.integration_residuals(x, 0.5 * (v[:-1, :6] + v[1:, :6]), h[:, 0], jacobians=False)[0]
    for label, expected in (("velocity_integration", v[1:] - v[:-1] - h * (a[:-1] + a[1:]) / 2), ("base_integration", residual),
                            ("joint_integration", s[1:] - s[:-1] - h * (v[:-1, 6:] + v[1:, 6:]) / 2)):
        np.testing.assert_allclose(g[lay.rows[label]], expected, rtol=1e-12, atol=1e-12, err_msg=label)
