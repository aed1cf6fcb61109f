"""Steps per phase: a phase's own step builds unequal intervals that every step-reading row, the cost, the
warm start and the verifier take; phases at the task's step build the same NLP bit for bit; flip_tilt."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import lietraj
from lietraj import Costs, Phase, Target, build_problem, load_robot
from lietraj.phases import TimeGrid
from lietraj.problem import SuccessSpec
from lietraj.result import Result
from lietraj.sim.perturbation import Perturbation
from lietraj.sim.trials import DELAY_S
from lietraj.tasks import load_problem, read_task
from lietraj.transcription import Transcription
from lietraj.warmstart import guess_from_trajectory, initial_guess


@functools.cache
def go2():
    return load_robot("go2")


def hop(flight_step: float | None, representation: str = "se3"):
    """The Go2 hop of tests/conftest.py (0.2 s stance, 0.16 s flight, 0.2 s stance at h = 0.02), its flight
    at its own step."""
    feet = tuple(go2().contact_groups)
    phases = [Phase(feet, 0.2), Phase((), 0.16, h=flight_step), Phase(feet, 0.2)]
    return build_problem(go2(), representation, phases, h=0.02, target=Target((0.1, 0.0, 0.0)), costs=Costs(w_a=1e-4),
                         name="hop", force_rate=20.0)


def test_a_phase_step_makes_its_intervals():
    problem = hop(0.01)
    assert problem.n_nodes == 10 + 16 + 10 + 1
    assert np.array_equal(problem.steps, [0.02] * 10 + [0.01] * 16 + [0.02] * 10)
    assert np.allclose(problem.times[[10, 26, 36]], [0.2, 0.36, 0.56])
    assert np.allclose(problem.node_steps[[0, 9, 10, 11, 26, 36]], [0.02, 0.02, 0.015, 0.01, 0.015, 0.02])
    bounds = problem.force_rate_bounds  # 20 N per 0.02 s step: the same 1000 N/s over every interval
    assert np.allclose(bounds / problem.steps, 1000.0)
    with pytest.raises(ValueError, match="not a whole number of steps h = 0.03"):
        hop(0.03)
    with pytest.raises(ValueError, match="non-positive step"):
        hop(-0.01)


def test_phases_at_the_task_step_build_the_same_nlp_bit_for_bit():
    """Each phase given the task's step explicitly: the same rows, Jacobian entries, bounds and cost as without."""
    plain, explicit = Transcription(hop(None, "quat1")), Transcription(hop(0.02, "quat1"))
    z = initial_guess(plain.layout, sigma=0.01, seed=3)
    assert np.array_equal(plain.constraints(z, np.zeros(plain.n_constraints)), explicit.constraints(z, np.zeros(explicit.n_constraints)))
    assert np.array_equal(plain.jacobian(z), explicit.jacobian(z)) and np.array_equal(plain.pattern.cols, explicit.pattern.cols)
    assert all(np.array_equal(a, b) for a, b in zip(plain.variable_bounds(), explicit.variable_bounds()))
    assert np.array_equal(plain.constraint_lower, explicit.constraint_lower)
    assert plain.cost(z) == explicit.cost(z)
    assert np.array_equal(plain.problem.times, 0.02 * np.arange(plain.problem.n_nodes))


def test_the_cost_weighs_each_node_by_its_time():
    """A finer flight does not weigh the flight more: the cost of a constant posture error is the same."""
    coarse, fine = (Transcription(hop(step)) for step in (None, 0.01))
    costs = []
    for t in (coarse, fine):
        z = initial_guess(t.layout)
        z[t.layout.acc_idx[:, 6:]] = 1.0
        costs.append(t.cost(z))
    assert np.isclose(costs[0], costs[1], rtol=1e-12)


@functools.cache
def fine_flight_hop() -> Result:
    result = lietraj.solve(hop(0.01))
    assert result.converged, result.message
    return result


def test_a_hop_with_a_finer_flight_verifies_and_the_verifier_reads_its_times():
    """Solved with a 0.01 s flight, the hop passes every check; read on evenly spaced times (the same
    arrays, the wrong clock), its integrations and momenta no longer hold."""
    result = fine_flight_hop()
    report = result.verify  # solve verified it
    assert report["passed"], report["failed"]
    even = Result(**{**vars(result), "times": np.linspace(0.0, result.times[-1], len(result.times))})
    wrong = lietraj.verify(even, go2())
    assert {"velocity_integration", "joint_integration"} <= set(wrong["failed"])


def test_a_finer_grid_starts_from_a_trajectory_on_unequal_steps():
    """The fine-flight solution resampled onto its own grid is its own decision vector (times, and the
    accelerations from the centred steps)."""
    result = fine_flight_hop()
    t = Transcription(hop(0.01))
    guess = guess_from_trajectory(t.layout, result)
    lay = t.layout
    assert np.allclose(guess[lay.vel_idx], result.v) and np.allclose(guess[lay.acc_idx[:-1]], result.a[:-1], atol=1e-9)


def test_task_file_phase_step_and_the_cli_scale(tmp_path):
    text = (lietraj.tasks.task_path("big-jump").read_text()
            .replace("contacts = []\nduration = 0.3", "contacts = []\nduration = 0.3\nh = 0.025"))
    path = tmp_path / "jump.toml"
    path.write_text(text)
    assert read_task(path).phases[1].h == 0.025
    problem = load_problem(path)
    assert problem.n_nodes == read_task("big-jump").n_nodes + 6 and read_task(path).n_nodes == problem.n_nodes
    halved = load_problem(path, h=0.025)  # --h scales every phase's step
    assert set(np.round(halved.steps, 12)) == {0.025, 0.0125}
    assert np.isclose(halved.times[-1], problem.times[-1])
    path.write_text(text.replace("h = 0.025", "h = -1"))
    with pytest.raises(ValueError, match=r"phases\[1\].h must be positive"):
        read_task(path)


def test_flip_tilt_needs_a_flip_axis_and_an_angle_below_a_right_angle():
    robot = go2()
    feet = tuple(robot.contact_groups)
    phases = [Phase(feet, 0.2), Phase((), 0.1), Phase(feet, 0.2)]
    with pytest.raises(ValueError, match="flip_tilt needs a flip axis"):
        build_problem(robot, "se3", phases, h=0.02, flip_tilt=0.3)
    with pytest.raises(ValueError, match="strictly between 0 and pi/2"):
        build_problem(robot, "se3", phases, h=0.02, success=SuccessSpec(flip_axis=(1.0, 0.0, 0.0)), flip_tilt=2.0)
    problem = build_problem(robot, "se3", phases, h=0.02, success=SuccessSpec(flip_axis=(2.0, 0.0, 0.0)), flip_tilt=0.3)
    t = Transcription(problem)
    rows = t.rows_of("flip_plane")
    assert len(rows) == problem.n_nodes
    values = t.constraints(initial_guess(t.layout), np.zeros(t.n_constraints))[[row.start for row in rows]]
    assert np.allclose(values, 1.0) and np.isclose(t.constraint_lower[rows[0].start], np.cos(0.3))


def test_the_verified_side_flip_passes_every_check_in_one_command():
    """problems/go2-sideflip-verified.toml (a [flip] table and a slow touch-down), from its own warm start with
    lietraj's settings (about 20 s): converged, a full turn about the roll axis, every check of the verifier, and
    executed in MuJoCo on a state 2 ms late."""
    result = lietraj.run_task("go2-sideflip-verified")
    assert result.converged and result.task_done, result.message
    assert result.verify["passed"], result.verify["failed"]
    assert set(np.round(np.diff(result.times), 9)) == {0.1, 0.02}  # the file's far step, a side flip's near one
    turn = lietraj.verify.rotation_sum(result.q)
    assert turn[0] < np.radians(-330) and np.linalg.norm(turn[1:]) < np.tan(np.radians(20)) * abs(turn[0])
    late = lietraj.simulate(result, perturbation=Perturbation(delay_s=DELAY_S))
    assert late.executed, (late.failed, late.fall_reason)  # landing at the flight's speed it slid, 10.7 cm off the plan


def test_the_verified_back_flip_passes_every_check_and_runs_in_mujoco_in_one_command():
    """problems/g1-backflip-verified.toml, the study's G1 back-flip from its own warm start with lietraj's
    settings (about 75 s, 184 iterations): converged, a full turn about the pitch axis, every check of the verifier,
    and executed in MuJoCo under its controller (the balance controller, which its lead on flat feet sets), also
    on a state 2 ms late (the balance PD at the G1's 3.5 Hz) and pushed forward at 0.2 m/s before the take-off
    (its feet's corners held to a tenth of the weight's share at least: docs/simulation.md)."""
    result = lietraj.run_task("g1-backflip-verified")
    assert result.converged and result.task_done, result.message
    assert result.verify["passed"], result.verify["failed"]
    turn = lietraj.verify.rotation_sum(result.q)
    off_axis = np.linalg.norm(turn[[0, 2]])
    assert turn[1] < np.radians(-330) and off_axis < np.tan(np.radians(20)) * abs(turn[1])
    report = lietraj.simulate(result)
    assert report.controller == "balance" and report.executed, (report.failed, report.fall_reason)
    late = lietraj.simulate(result, perturbation=Perturbation(delay_s=DELAY_S))  # at 5 Hz it fell after the landing
    assert late.executed, (late.failed, late.fall_reason)
    pushed = lietraj.simulate(result, perturbation=Perturbation(push=(0.49, (0.2, 0.0, 0.0))))  # forward, before the take-off
    assert pushed.executed, (pushed.failed, pushed.fall_reason)  # with the flat feet's least force at 0.3 it fell


def test_the_solo12_side_flip_from_its_short_task_runs_in_mujoco_under_a_perturbed_world():
    """problems/solo12-sideflip-verified.toml, the task and [flip] with its lead only (about 15 s, 88 iterations):
    every check of the verifier, and executed in MuJoCo under one perturbed trial (masses, friction 0.7, a push,
    2 ms of delay: seed 0 of ``lietraj simulate --trials``)."""
    from lietraj.sim.trials import run_trials

    result = lietraj.run_task("solo12-sideflip-verified")
    assert result.converged and result.task_done and result.verify["passed"], (result.message, result.verify["failed"])
    assert lietraj.verify.rotation_sum(result.q)[0] < np.radians(-330)
    (trial,) = run_trials(result, 1)
    assert trial.executed, (trial.failed, trial.fall_reason)


def test_a_time_grid_holds_each_node_from_one_interval_middle_to_the_next():
    """Steps 0.02, 0.02, 0.01, 0.01: node k holds t_k - h_{k-1}/2 .. t_k + h_k/2, the times nearest to it."""
    grid = TimeGrid([0.0, 0.02, 0.04, 0.05, 0.06])
    assert np.allclose(grid.steps, [0.02, 0.02, 0.01, 0.01]) and np.allclose(grid.steps_before, [0.02, 0.02, 0.02, 0.01, 0.01])
    assert np.allclose(grid.hold_starts, [-0.01, 0.01, 0.03, 0.045, 0.055])
    assert np.allclose(grid.holds, [0.02, 0.02, 0.015, 0.01, 0.01])
    times = [-1.0, 0.0, 0.0099, 0.0101, 0.0449, 0.0451, 0.06, 2.0]
    assert [grid.node_at(t) for t in times] == [0, 0, 0, 1, 2, 3, 4, 4]
    assert [grid.node_at(t) for t in times] == [int(np.argmin(np.abs(grid.times - np.clip(t, 0.0, 0.06)))) for t in times]
    assert grid.elapsed(0.04, 2) == pytest.approx(0.01) and grid.elapsed(-1.0, 0) == pytest.approx(0.01)
    assert not grid.past_end(0.0599) and grid.past_end(0.06)
    with pytest.raises(ValueError, match="node times must increase"):
        TimeGrid([0.0, 0.02, 0.02])
