"""solve(warm_start_flight=turning / ballistic): the warm start's base turning at the hint's rate, and for ballistic
its flights on a free fall's parabola."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lietraj import Phase, build_problem, load_robot, solve
from lietraj.phases import node_steps
from lietraj.tasks import load_problem
from lietraj.transcription import Transcription
from lietraj.warmstart import ballistic_flights, initial_guess
from test_terrain import GO2_HOP


@pytest.fixture(scope="module")
def sideflip():
    """The Go2 side-flip with the still warm start as its own (its [flip] would turn it)."""
    return load_problem("go2-sideflip-verified", warm_start_flight="still")


def test_ballistic_flight_is_a_free_fall_that_turns_as_the_hint(sideflip):
    """Lifted only off the ground, the lift's Euler steps are the intervals' velocities (exact on a parabola:
    each is the fall's mean velocity over its interval), falling at g, and the turns add up to the hint's."""
    lift, linear, angular = ballistic_flights(sideflip)
    airborne = ~sideflip.in_contact().any(axis=1)
    assert np.all(lift[~airborne] == 0) and np.all(lift[airborne] > 0)
    steps = np.diff(sideflip.times)
    assert np.allclose(np.diff(lift), steps * linear[1:, 2], atol=1e-12)
    falling = airborne[1:] & airborne[:-1]  # intervals k-1, k both in flight
    assert np.allclose(np.diff(linear[1:, 2])[falling[1:]] / (0.5 * (steps[1:] + steps[:-1]))[falling[1:]], -9.81)
    hint = sideflip.orientation_hint
    assert np.allclose((steps[:, None] * angular[1:]).sum(axis=0), np.asarray(hint.axis) * hint.angle)


def test_ballistic_warm_start_has_the_flights_velocities_and_their_accelerations(sideflip):
    layout = Transcription(sideflip).layout
    still_z, z = initial_guess(layout), initial_guess(layout, flight="ballistic")
    assert not np.any(still_z[layout.vel_idx])  # the default keeps the study's warm start (docs/study-settings.md)
    lift, linear, angular = ballistic_flights(sideflip)
    base = [pin.XYZQUATToSE3(q[:7]) for q in Transcription(sideflip).trajectory(z)["q"]]
    still = [pin.XYZQUATToSE3(q[:7]) for q in Transcription(sideflip).trajectory(still_z)["q"]]
    assert np.allclose([b.translation - s.translation for b, s in zip(base, still)], np.outer(lift, [0, 0, 1]), atol=1e-9)
    v, a = z[layout.vel_idx], z[layout.acc_idx]
    for k in range(1, sideflip.n_nodes):
        assert np.allclose(base[k - 1].rotation @ v[k, :3], linear[k], atol=1e-9)
        assert np.allclose(base[k - 1].rotation @ v[k, 3:6], angular[k], atol=1e-9)
    assert np.allclose(np.diff(v, axis=0), node_steps(sideflip.steps)[:-1, None] * a[:-1], atol=1e-9)


def test_turning_warm_start_has_the_hints_angular_velocity_only(sideflip):
    layout = Transcription(sideflip).layout
    z, still_z = initial_guess(layout, flight="turning"), initial_guess(layout)
    assert np.array_equal(z[layout.base_idx], still_z[layout.base_idx])  # not lifted
    ballistic = initial_guess(layout, flight="ballistic")
    v = z[layout.vel_idx]
    assert not np.any(v[:, :3]) and np.any(v[:, 3:6])
    assert np.allclose(v[:, 3:6], ballistic[layout.vel_idx][:, 3:6], atol=1e-12)


def test_flight_is_validated_and_recorded():
    problem = build_problem(load_robot("go2"), "se3", [Phase(("FL_foot", "FR_foot", "RL_foot", "RR_foot"), 0.1), Phase((), 0.1),
                                                      Phase(("FL_foot", "FR_foot", "RL_foot", "RR_foot"), 0.1)], h=0.05)
    with pytest.raises(ValueError, match="flight must be one of still, turning, ballistic"):
        solve(problem, warm_start_flight="thrown")
    assert solve(problem, warm_start_flight="ballistic", max_iter=1, verify=False).options["warm_start_flight"] == "ballistic"


# the terrain tests' Go2 hop, its flight warm start named (a str.format field) and a turn to follow
TURNING_HOP = GO2_HOP.replace("h = 0.02", 'h = 0.02\nwarm_start_flight = "{flight}"') + "[orientation_hint]\nphase = 1\nangle = 0.5\n"


def test_task_files_flight_reaches_the_solve_and_the_cli_overrides_it(tmp_path, monkeypatch):
    """``warm_start_flight`` in a task file: run_task starts from that warm start (the turning one, not the
    still one), result.options and summary.json record it, and ``lietraj solve --warm-start-flight`` replaces it."""
    import json

    import lietraj.run
    from lietraj.cli import main
    from lietraj.run import run_task

    path = tmp_path / "hop.toml"
    path.write_text(TURNING_HOP.format(flight="turning"))
    problem = load_problem(path)
    assert problem.formulation.warm_start_flight == "turning" and load_problem("walk").formulation.warm_start_flight == "still"
    layout = Transcription(problem).layout
    turning, still = initial_guess(layout), initial_guess(layout, flight="still")
    assert np.array_equal(turning, initial_guess(layout, flight="turning")) and not np.array_equal(turning, still)
    started_from = []
    solve_for_real = lietraj.run.solve
    monkeypatch.setattr(lietraj.run, "solve", lambda problem, guess, **kwargs: started_from.append(guess) or solve_for_real(problem, guess, **kwargs))
    assert run_task(path, max_iter=1).options["warm_start_flight"] == "turning"
    assert np.array_equal(started_from[-1], turning)
    assert run_task(path, warm_start_flight="still", max_iter=1).options["warm_start_flight"] == "still"
    assert np.array_equal(started_from[-1], still)
    for extra, recorded in (([], "turning"), (["--warm-start-flight", "still"], "still")):
        main(["solve", str(path), "--out", str(tmp_path / recorded), "--no-viz", "--quiet", "--max-iter", "1", *extra])
        assert json.loads((tmp_path / recorded / "summary.json").read_text())["warm_start_flight"] == recorded


def test_task_files_bad_flight_is_one_line(tmp_path, capsys):
    from lietraj.cli import main

    path = tmp_path / "hop.toml"
    path.write_text(TURNING_HOP.format(flight="thrown"))
    with pytest.raises(ValueError, match=f"{path}: warm_start_flight must be one of still, turning, ballistic, got 'thrown'"):
        load_problem(path)
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warm_start_flight must be one of still, turning, ballistic, got 'thrown'" in err[0]
