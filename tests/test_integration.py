"""The integration option (lietraj.problem.INTEGRATION_FORMS): Euler's rows as before, the trapezoid's
needing the node dynamics, the option through task files, results and trajectory files, and the verifier
reading a plan in its own scheme. The trapezoid's Jacobian against finite differences:
tests/test_transcription.py (test_trapezoid_integration_matches_finite_differences)."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from cases import random_state, small_problem, trapezoid_problem

import lietraj
from lietraj import Costs, Formulation, Phase, Target, build_problem, load_robot
from lietraj.io import export_json, load_result, load_trajectory, save_result
from lietraj.phases import node_steps
from lietraj.result import Result
from lietraj.tasks import load_problem
from lietraj.transcription import Transcription


def test_euler_is_the_default_and_its_rows_are_semi_implicit_euler():
    """integration = euler builds the NLP of before the option, bit for bit: the same transcription as
    the default, and its rows exactly v_{k+1} - v_k - hbar_k a_k, x_{k+1} (-) (x_k (+) h_k V_{k+1}),
    s_{k+1} - s_k - h_k v_{k+1, joints}, on the columns of y_{k+1}, y_k, the one rate and the durations."""
    problem = small_problem("go2", "quat2")
    assert problem.formulation.integration == "euler"
    default, explicit = Transcription(problem), Transcription(problem.with_formulation(integration="euler"))
    z = random_state(default, 4, 0.3)
    g = default.constraints(z, np.zeros(default.n_constraints))
    np.testing.assert_array_equal(g, explicit.constraints(z, np.zeros(explicit.n_constraints)))
    np.testing.assert_array_equal(default.jacobian(z), explicit.jacobian(z))
    assert np.array_equal(default.pattern.rows, explicit.pattern.rows) and np.array_equal(default.pattern.cols, explicit.pattern.cols)
    lay, h = default.layout, default.steps(z)[:, None]
    v, a, x, s = (z[cols] for cols in (lay.vel_idx, lay.acc_idx, lay.base_idx, lay.joint_idx))
    chain = lay.rep.integration_chain(x, v[1:, :6], h[:, 0]).residual
    for label, expected, rates in (("velocity_integration", v[1:] - v[:-1] - node_steps(h[:, 0])[:-1, None] * a[:-1], lay.acc_idx[:-1]),
                                   ("base_integration", chain, lay.vel_idx[1:, :6]),
                                   ("joint_integration", s[1:] - s[:-1] - h * v[1:, 6:], lay.vel_idx[1:, 6:])):
        rows = lay.rows[label]
        np.testing.assert_array_equal(g[rows], expected, err_msg=label)
        matrix = default.pattern.csr(np.ones(default.pattern.nnz))
        for k in range(len(rows)):
            cols = set(matrix[rows[k]].indices)
            ends = lay.base_idx if label == "base_integration" else lay.vel_idx if label == "velocity_integration" else lay.joint_idx
            assert cols - set(lay.step_idx) == set(ends[k]) | set(ends[k + 1]) | set(rates[k]), (label, k)


def test_the_trapezoid_needs_the_node_dynamics_and_a_known_form():
    robot = load_robot("go2")
    phases = [Phase(tuple(robot.contact_groups), 0.05)]
    with pytest.raises(ValueError, match='set dynamics = "node"'):
        build_problem(robot, "se3", phases, h=0.05, formulation=Formulation(integration="trapezoid"))
    with pytest.raises(ValueError, match="integration must be one of euler, trapezoid"):
        build_problem(robot, "se3", phases, h=0.05, formulation=Formulation(dynamics="node", integration="rk4"))
    trapezoid = Formulation(dynamics="node", integration="trapezoid")
    assert build_problem(robot, "se3", phases, h=0.05, formulation=trapezoid).formulation == trapezoid


def test_the_task_file_key_and_load_problem(tmp_path):
    text = lietraj.tasks.task_path("big-jump").read_text()  # a study task: dynamics = "node"
    path = tmp_path / "jump.toml"
    path.write_text('integration = "trapezoid"\n' + text)
    assert load_problem(path).formulation.integration == "trapezoid"
    assert load_problem("big-jump", integration="trapezoid").formulation.integration == "trapezoid"
    assert load_problem("big-jump").formulation.integration == "euler"
    path.write_text('integration = "midpoint"\n' + text)
    with pytest.raises(ValueError, match="jump.toml: integration must be one of"):
        load_problem(path)
    with pytest.raises(ValueError, match='set dynamics = "node"'):
        load_problem("big-jump", dynamics="average", integration="trapezoid")


@functools.cache
def trapezoid_hop() -> Result:
    """The Go2 hop of tests/test_steps.py (0.2 s stance, 0.16 s flight, 0.2 s stance at h = 0.02 s) under
    the trapezoid. Ipopt does not meet its tolerance within its 200 iterations (docs/verification.md,
    "The integration"); the last iterate is feasible to 1e-3 and passes every check."""
    robot = load_robot("go2")
    feet = tuple(robot.contact_groups)
    phases = [Phase(feet, 0.2), Phase((), 0.16), Phase(feet, 0.2)]
    problem = build_problem(robot, "se3", phases, h=0.02, target=Target((0.1, 0.0, 0.0)), costs=Costs(w_a=1e-4),
                            formulation=Formulation(dynamics="node", integration="trapezoid"), name="hop", force_rate=20.0)
    return lietraj.solve(problem)


def test_a_trapezoid_plan_verifies_in_its_scheme_and_fails_read_as_euler():
    result = trapezoid_hop()
    assert result.integration == "trapezoid"
    report = result.verify
    assert report["passed"], report["failed"]
    as_euler = lietraj.verify(Result(**{**vars(result), "integration": None}), load_robot("go2"))  # an old result: euler
    assert {"velocity_integration", "joint_integration", "linear_momentum", "angular_momentum"} <= set(as_euler["failed"])


def test_an_euler_plan_fails_read_as_a_trapezoid(go2_hop):
    report = lietraj.verify(Result(**{**vars(go2_hop), "integration": "trapezoid"}), load_robot("go2"))
    assert go2_hop.verify["passed"]
    assert {"velocity_integration", "joint_integration", "linear_momentum", "angular_momentum"} <= set(report["failed"])


def test_the_scheme_is_kept_in_result_and_trajectory_files(tmp_path):
    result = trapezoid_hop()
    save_result(result, tmp_path / "hop.npz")
    assert load_result(tmp_path / "hop.npz").integration == "trapezoid"
    export_json(result, tmp_path / "hop.json")
    loaded = load_trajectory(tmp_path / "hop.json")
    assert loaded.integration == "trapezoid" and lietraj.verify(loaded, load_robot("go2"))["passed"]


def test_the_trapezoid_problem_of_the_derivative_tests_has_what_they_need():
    """Unequal steps, free durations at the phases' edges, the node dynamics."""
    problem = trapezoid_problem("tiny", "se3")
    assert problem.formulation.dynamics == "node" and len(problem.free_durations) == 2 and len(set(problem.steps)) == 3
