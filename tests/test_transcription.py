"""The transcription's analytic Jacobians against central finite differences, kind by kind,
for every representation on all three robots, at random states drawn by hypothesis;
the assembled pattern (complete, no duplicates, no empty rows); cost gradient.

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
from lietraj.representations import REPRESENTATIONS
from lietraj.transcription import Transcription

ROBOTS = ("go2", "g1", "talos")
KINDS = (
    "start", "target", "dynamics", "kinematics", "friction", "force_norm", "clearance",
    "velocity_integration", "base_integration", "joint_integration", "no_slip", "force_rate",
)


@functools.cache
def robot(name):
    return load_robot(name)


@functools.cache
def small_transcription(robot_name: str, representation: str) -> Transcription:
    """Four nodes that hold every constraint kind: all contacts, one group, flight, all contacts; with
    the whole-body clearance, so the clearance rows hold free contact points and joint origins."""
    r = robot(robot_name)
    groups = tuple(r.contact_groups)
    phases = [Phase(groups, 0.05), Phase(groups[:1], 0.05), Phase((), 0.05)]
    problem = build_problem(r, representation, 0.05, phases, (0.1, 0.0, 0.0), force_rate=100.0, w_q=0.3, w_a=0.2,
                            body_clearance=True)
    return Transcription(problem)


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
    z = rng.normal(scale=spread, size=t.n_variables)
    stance = t.problem.robot.stance_q[7:]
    low, high = t.model.lowerPositionLimit[7:], t.model.upperPositionLimit[7:]
    for k in range(t.problem.n_nodes):
        z[t.joint_idx[k]] = np.clip(stance + spread * rng.normal(size=t.nj), low, high)
        z[t.base_idx[k]] = t.rep.from_pose(random_pose(rng, spread / 2))
        if t.nx == 7:
            z[t.base_idx[k]][3:] *= rng.uniform(0.5, 2.0)
        for index in t.force_idx[k].values():
            z[index] = rng.normal(scale=100.0, size=3)
    return z


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
@settings(max_examples=3, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.sampled_from([0.05, 0.3, 1.0]))
def test_every_constraint_block_matches_finite_differences(robot_name, representation, seed, spread):
    """Each constraint kind's rows of the assembled sparse Jacobian equal central differences of g."""
    t = small_transcription(robot_name, representation)
    pattern, data = t.build_pattern()
    z = random_state(t, seed, spread)
    analytic = pattern.csr(t.jacobian(z, data)).toarray()
    numeric = jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints)), z, eps=1e-6)
    kinds_seen = set()
    for kind in KINDS:
        rows = np.concatenate([np.arange(label.start, label.stop) for label in t.rows_of(kind)])
        kinds_seen.add(kind)
        try:
            assert_jacobian_close(analytic[rows], numeric[rows], rtol=1e-6)
        except AssertionError as error:
            raise AssertionError(f"{kind} ({robot_name}, {representation}): {error}") from None
    assert kinds_seen == {label.kind for label in t.row_labels}


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
@pytest.mark.parametrize("robot_name", ROBOTS)
def test_pattern_is_complete_unique_and_has_no_empty_row(robot_name, representation):
    """Finite differences are zero outside the declared pattern; no duplicates; every row has an entry."""
    t = small_transcription(robot_name, representation)
    pattern, data = t.build_pattern()
    z = random_state(t, 7, 0.3)
    numeric = jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints)), z, eps=1e-6)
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
    joints = t.model.njoints - 1
    for node in range(t.n_nodes):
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
    for _, joint in t.force_slots:  # as if a pass had stopped at a node where the hands push
        t.fext[joint].vector = np.full(6, 1e3)
    t.fext_holds_last_node = False
    np.testing.assert_array_equal(t.constraints(z2, np.zeros(t.n_constraints)), fresh)


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
def test_jacobian_reuses_the_constraints_state_only_at_the_same_point(representation):
    """The Jacobian takes the configurations, placements, wrenches (and the base integration's value
    pass) of the constraint evaluation at the same point, and computes its own anywhere else (also when
    the caller changed the same array in place): each time the Jacobian of a fresh transcription."""
    t = small_transcription("g1", representation)
    _, data = t.build_pattern()

    def fresh_jacobian(z):
        other = Transcription(t.problem)
        return other.jacobian(z, other.build_pattern()[1])

    z = random_state(t, 3, 0.3)
    for before in (z, random_state(t, 4, 0.3)):
        t.constraints(before, np.zeros(t.n_constraints))
        np.testing.assert_array_equal(t.jacobian(z, data.copy()), fresh_jacobian(z))
    t.constraints(z, np.zeros(t.n_constraints))
    z[t.joint_idx[2]] += 0.05
    z[t.vel_idx[1, 3:6]] += 0.5  # and a base twist, which the integration's value pass depends on
    np.testing.assert_array_equal(t.jacobian(z, data.copy()), fresh_jacobian(z))


def test_jacobian_is_the_same_whatever_the_chunk_of_nodes(monkeypatch):
    """The RNEA derivatives go into the Jacobian a run of nodes at a time (sized to stay in the cache):
    node by node, two at a time and all at once give the same entries."""
    import lietraj.transcription as transcription

    problem = small_transcription("talos", "quat3").problem
    z = random_state(small_transcription("talos", "quat3"), 5, 0.3)
    jacobians = []
    for nodes in (1, 2, problem.n_nodes):
        size = 3 * problem.robot.model.nv ** 2 * 8
        monkeypatch.setattr(transcription, "CHUNK_BYTES", nodes * size)
        t = Transcription(problem)
        assert t.chunk == nodes
        jacobians.append(t.jacobian(z, t.build_pattern()[1]))
    np.testing.assert_array_equal(jacobians[0], jacobians[2])
    np.testing.assert_array_equal(jacobians[1], jacobians[2])


@pytest.mark.parametrize("form", ["norm", "scaled", "squared"])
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
    pattern, data = t.build_pattern()
    z = random_state(t, seed, 0.3)
    z[t.force_cols] = np.random.default_rng(seed).normal(scale=scale, size=t.force_cols.shape)
    rows = np.concatenate([np.arange(label.start, label.stop) for label in t.rows_of("force_norm")])
    analytic = pattern.csr(t.jacobian(z, data)).toarray()[rows]
    numeric = jacobian_fd(lambda y: t.constraints(y, np.zeros(t.n_constraints))[rows], z, eps=1e-6)
    assert_jacobian_close(analytic, numeric, rtol=1e-6)
    g = t.constraints(z, np.zeros(t.n_constraints))[rows]
    norms = np.linalg.norm(z[t.force_cols], axis=1)
    for factor in (0.999, 1.001):  # the same set: inside just below the limit, outside just beyond it
        z[t.force_cols] *= (factor * problem.force_limit / norms)[:, None]
        g = t.constraints(z, np.zeros(t.n_constraints))[rows]
        assert np.all((g <= t.constraint_upper[rows]) == (factor < 1))
        z[t.force_cols] *= (norms / (factor * problem.force_limit))[:, None]


def test_force_bound_form_is_validated():
    r = robot("go2")
    with pytest.raises(ValueError, match="force_bound must be one of"):
        build_problem(r, "se3", 0.05, [Phase(tuple(r.contact_groups), 0.05)], force_bound="cubic")
