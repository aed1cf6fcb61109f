"""Solving: a small Go2 hop with every representation, the Result's contents, and bad input."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

import lietraj
from lietraj import Phase, Target, build_problem, load_robot
from lietraj.representations import REPRESENTATIONS
from lietraj.transcription import Transcription
from lietraj.verify import TOLERANCES
from lietraj.warmstart import initial_guess


@functools.cache
def go2():
    return load_robot("go2")


def hop(representation: str, **kwargs):
    """Go2 hops 10 cm forward: 0.2 s stance, 0.1 s flight, 0.2 s stance at h = 0.02 s."""
    feet = tuple(go2().contact_groups)
    return build_problem(go2(), representation, [Phase(feet, 0.2), Phase((), 0.1), Phase(feet, 0.2)], h=0.02,
                         target=Target((0.1, 0.0, 0.0)), name="hop", **kwargs)


@pytest.mark.parametrize("representation", [name for name in REPRESENTATIONS if name != "quat3"])  # quat3: below
def test_small_hop_converges(representation):
    result = lietraj.solve(hop(representation))
    assert result.converged, result.message
    assert result.constraint_violation < 1e-4
    assert np.allclose(result.q[-1][:3], go2().stance_q[:3] + [0.1, 0.0, 0.0], atol=1e-4)
    assert 0 < result.iterations < 60


def test_quat3_is_solved_faithfully_and_reported():
    """The paper reports quat3 converging nowhere; here it must at least come back with Ipopt's status."""
    result = lietraj.solve(hop("quat3"))
    assert isinstance(result.status, int) and result.message
    assert result.n_constraints == Transcription(hop("quat3")).n_constraints


def test_result_holds_trajectory_and_statistics():
    problem = hop("se3")
    result = lietraj.solve(problem)
    n, model = problem.n_nodes, go2().model
    assert result.q.shape == (n, model.nq) and result.v.shape == (n, model.nv) and result.a.shape == (n, model.nv)
    assert result.tau.shape == (n, model.nv - 6)
    assert result.forces.shape == result.positions.shape == (n, 4, 3)
    assert np.allclose(result.times, 0.02 * np.arange(n))
    assert result.jac_evals > 0 and result.con_evals > 0 and result.obj_evals > 0 and result.grad_evals > 0
    assert 0 < result.callback_time_s < result.wall_time_s
    flight = ~result.in_contact.any(axis=1)
    assert flight.sum() == 5 and np.all(result.forces[flight] == 0)
    stance = result.in_contact.all(axis=1)
    assert np.allclose(result.forces[stance, :, 2].sum(axis=1).mean(), problem.weight, rtol=0.3)
    norms = np.linalg.norm(result.q[:, 3:7], axis=1)
    assert np.allclose(norms, 1.0)


def test_ipopt_failure_is_a_result_not_an_exception():
    result = lietraj.solve(hop("se3"), max_iter=2, verify=False)
    assert not result.converged and result.status == -1 and "Maximum" in result.message
    assert result.verify == {} and result.task_done is False  # verify=False: judged, not verified


def test_the_verified_stop_ends_at_the_first_iterate_that_passes(monkeypatch):
    """stop = "verified" asks about every iterate and ends at the first that is feasible, does the task and passes
    the verifier, before Ipopt's optimum here; stop = "converged" waits for Ipopt's own test."""
    from lietraj import nlp

    asked = []

    def recording(transcription, solver, z, options, feasible_within):
        asked.append((solver.iterations, z.copy(), verified_iterate(transcription, solver, z, options, feasible_within)))
        return asked[-1][2]

    verified_iterate = nlp.verified_iterate
    monkeypatch.setattr(nlp, "verified_iterate", recording)
    optimum = lietraj.solve(hop("se3"), stop="converged")
    assert not asked and optimum.status == 0 and optimum.options["stop"] == "converged"
    early = lietraj.solve(hop("se3"))
    assert [passed for _, _, passed in asked] == [False] * (len(asked) - 1) + [True]
    assert [iteration for iteration, _, _ in asked] == list(range(1, len(asked) + 1))
    assert early.iterations == len(asked) < optimum.iterations
    assert np.array_equal(early.decision, asked[-1][1]) and early.converged and "first verified iterate" in early.message
    assert early.verify["passed"] and early.task_done and early.constraint_violation <= 1e-4
    assert early.options["stop"] == "verified"
    with pytest.raises(ValueError, match="stop must be one of converged, verified, got 'optimal'"):
        lietraj.solve(hop("se3"), stop="optimal")


def test_bad_input_is_named():
    robot = go2()
    feet = tuple(robot.contact_groups)
    with pytest.raises(ValueError, match="unknown representation 'euler'.*se3"):
        build_problem(robot, "euler", [Phase(feet, 0.1)], h=0.02)
    with pytest.raises(ValueError, match="time step h must be positive"):
        build_problem(robot, "se3", [Phase(feet, 0.1)], h=0.0)
    with pytest.raises(ValueError, match="at least one phase"):
        build_problem(robot, "se3", [], h=0.02)
    with pytest.raises(ValueError, match="non-positive duration"):
        build_problem(robot, "se3", [Phase(feet, -1.0)], h=0.02)
    with pytest.raises(ValueError, match="unknown contact group.*'left_paw'"):
        build_problem(robot, "se3", [Phase(("left_paw",), 0.1)], h=0.02)
    target = robot.stance_q.copy()
    target[8] = 10.0
    with pytest.raises(ValueError, match="joint limits at \\['FL_thigh_joint'\\]"):
        build_problem(robot, "se3", [Phase(feet, 0.1)], h=0.02, start_q=target)


def test_bad_warm_start_is_named():
    problem = hop("se3")
    guess = initial_guess(Transcription(problem).layout)
    with pytest.raises(ValueError, match="warm start has shape"):
        lietraj.solve(problem, guess[:-1])
    guess[3] = np.nan
    with pytest.raises(ValueError, match="1 non-finite"):
        lietraj.solve(problem, guess)


def test_contact_frame_not_in_model_is_named(tmp_path):
    robot = go2()
    with pytest.raises(ValueError, match="no frame 'FL_hoof'"):
        lietraj.custom_robot("dog", robot.urdf_path, robot.stance_q, {"paw": [lietraj.ContactPoint("p", "FL_hoof", (0, 0, 0))]})
    with pytest.raises(ValueError, match="unknown robot 'atlas'"):
        load_robot("atlas")
    with pytest.raises(ValueError, match="has no frame 'nope'"):
        robot.frame_id("nope")


def test_an_iterate_without_a_pose_is_an_evaluation_error_for_ipopt():
    """A zero quaternion mid-solve makes Ipopt step back (CyIpoptEvaluationError), not crash the solve."""
    import cyipopt

    from lietraj.nlp import TrajectoryNLP

    problem = hop("quat2")
    t = Transcription(problem)
    nlp = TrajectoryNLP(t)
    z = initial_guess(t.layout)
    z[t.layout.base_idx[3][3:]] = 0.0
    with pytest.raises(cyipopt.CyIpoptEvaluationError, match="quaternion"):
        nlp.constraints(z)
    with pytest.raises(cyipopt.CyIpoptEvaluationError):
        nlp.jacobian(z)
    with pytest.raises(ValueError, match="warm start: a node's base coordinates name no pose"):
        lietraj.solve(problem, z)


def test_own_robot_end_to_end(tmp_path):
    """A robot of your own (README's example): solve, verify and plot it, passing the robot where it is not found by name."""
    from lietraj.viz import plot_result

    base = go2()
    feet = {f"{leg}_foot": [lietraj.ContactPoint(f"{leg}_sole", f"{leg}_foot", (0.0, 0.0, 0.0))] for leg in ("FL", "FR", "RL", "RR")}
    robot = lietraj.custom_robot("my-dog", base.urdf_path, base.stance_q, feet, package_dir=base.package_dir, ground_groups=tuple(feet))
    problem = build_problem(robot, "se3", [Phase(tuple(feet), 0.2), Phase((), 0.1), Phase(tuple(feet), 0.2)], h=0.02,
                            target=Target((0.1, 0.0, 0.0)))
    result = lietraj.solve(problem)
    assert result.converged and result.robot == "my-dog"
    assert result.verify["passed"] and not result.verify["failed"]  # solve verifies, as run_task does
    assert lietraj.verify(result)["passed"]  # the robot rebuilt from the URDF and contact frames the result keeps
    assert plot_result(result, tmp_path / "dog.png").stat().st_size > 10_000


def test_warm_start_from_a_coarser_solution(go2_hop):
    """A solution resampled onto its own grid gives back its decision vector; onto a grid twice as fine it
    starts far closer to feasible than the task's warm start (the rows off are those of the nodes between the
    coarse ones), and converges from there."""
    from conftest import go2_hop_problem

    from lietraj.nlp import constraint_violation
    from lietraj.warmstart import guess_from_trajectory

    same = guess_from_trajectory(Transcription(go2_hop_problem()).layout, go2_hop)
    assert np.abs(same - go2_hop.decision).max() < 1e-6
    feet = tuple(go2().contact_groups)
    fine = build_problem(go2(), "se3", [Phase(feet, 0.2), Phase((), 0.16), Phase(feet, 0.2)], h=0.01,
                         target=Target((0.1, 0.0, 0.0)), name="hop")
    transcription = Transcription(fine)
    resampled, cold = guess_from_trajectory(transcription.layout, go2_hop), initial_guess(transcription.layout)
    assert constraint_violation(transcription, resampled) < 0.05 * constraint_violation(transcription, cold)
    assert lietraj.solve(fine, resampled).converged
    cleared = build_problem(go2(), "se3", [Phase(feet, 0.2), Phase((), 0.16), Phase(feet, 0.2)], h=0.01,
                            target=Target((0.1, 0.0, 0.0)), body_clearance=True)  # more points (joint origins), never in contact: not needed
    assert len(cleared.points) > len(go2_hop.contact_names)
    assert np.all(np.isfinite(guess_from_trajectory(Transcription(cleared).layout, go2_hop)))


def test_warm_start_trajectory_must_fit_the_problem(go2_hop):
    from lietraj.warmstart import guess_from_trajectory

    feet = tuple(go2().contact_groups)
    longer = build_problem(go2(), "se3", [Phase(feet, 0.3), Phase((), 0.16), Phase(feet, 0.2)], h=0.02,
                           target=Target((0.1, 0.0, 0.0)))
    with pytest.raises(ValueError, match="trajectory lasts 0.56 s; the problem lasts 0.66 s"):
        guess_from_trajectory(Transcription(longer).layout, go2_hop)
    renamed = dataclasses.replace(go2_hop, contact_names=("a", "b", "c", "d"))
    with pytest.raises(ValueError, match="has no contact point FL_contact, FR_contact"):
        guess_from_trajectory(Transcription(longer).layout, renamed)


def test_a_torque_rate_bound_holds_in_the_solved_plan(go2_hop):
    """The Go2 hop loads a joint at 17 effort limits per second without a bound; with torque_rate = 5 (1/s) it
    converges and verifies (about a second), its stored torques change by at most 5 limits per second, and the
    verifier's figure says so."""
    from conftest import go2_hop_problem

    assert go2_hop.verify["torque_rate_share"] > 10.0
    result = lietraj.solve(dataclasses.replace(go2_hop_problem(), torque_rate=5.0))
    assert result.converged and result.verify["passed"], (result.message, result.verify["failed"])
    effort = load_robot("go2").model.effortLimit[6:]
    steps = np.diff(result.times)[:, None]
    share = np.abs(np.diff(result.tau, axis=0)) / (steps * effort)
    assert share.max() <= 5.0 * (1 + 1e-6)
    mismatch = 2 * TOLERANCES["torque_mismatch"] / (steps.min() * effort.min())  # the verifier's own torques may differ by this
    assert abs(result.verify["torque_rate_share"] - share.max()) <= mismatch
    assert result.options["torque_rate"] == 5.0 and go2_hop.options["torque_rate"] is None
