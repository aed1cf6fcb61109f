"""Phase durations as decisions: a duration range makes a column the solver moves, every step-reading row
follows it (their derivatives: tests/test_transcription.py, on the shared small problem), the result and
the verifier read the durations found, and bad ranges are one-line errors."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import lietraj
from lietraj import Costs, Phase, Target, build_problem, load_robot
from lietraj.result import Result
from lietraj.tasks import load_problem, read_task
from lietraj.transcription import Transcription
from lietraj.warmstart import guess_from_trajectory, initial_guess


@functools.cache
def go2():
    return load_robot("go2")


def hop(flight, total=None):
    """The Go2 hop of tests/test_steps.py (0.2 s stance, 0.16 s flight, 0.2 s stance at h = 0.02), its
    flight's duration ``flight`` (a number or a range)."""
    feet = tuple(go2().contact_groups)
    phases = [Phase(feet, 0.2), Phase((), flight), Phase(feet, 0.2)]
    return build_problem(go2(), "se3", phases, h=0.02, target=Target((0.1, 0.0, 0.0)), costs=Costs(w_a=1e-4), name="hop",
                         force_rate=20.0, total_duration=total)


def test_a_duration_range_is_a_variable_at_its_middle():
    problem = hop((0.12, 0.2))
    assert problem.n_nodes == 10 + 8 + 10 + 1  # the middle, 0.16 s, over h = 0.02
    (free,) = problem.free_durations
    assert (free.phase, free.first, free.count, free.lower, free.upper) == (1, 10, 8, 0.12, 0.2)
    t = Transcription(problem)
    z = initial_guess(t.layout)
    steps = t.layout.step_idx  # one step variable per flight interval, held equal by 7 rows
    assert steps.tolist() == list(range(t.n_variables - 8, t.n_variables)) and np.allclose(z[steps], 0.02)
    assert len(t.rows_of("equal_steps")) == 7
    low, high = t.variable_bounds()
    assert np.allclose(low[steps], 0.12 / 8) and np.allclose(high[steps], 0.2 / 8)
    z[steps] = 0.025
    assert np.allclose(t.steps(z)[10:18], 0.025) and np.allclose(t.steps(z)[:10], 0.02)


def test_fixed_durations_build_the_nlp_without_duration_columns():
    """A problem with no range has no duration variable and no row that reads one."""
    t = Transcription(hop(0.16))
    assert not len(t.layout.step_idx)
    assert not {"total_duration", "force_rate_per_second", "equal_steps"} & {label.kind for label in t.row_labels}


@functools.cache
def free_flight_hop() -> Result:
    result = lietraj.solve(hop((0.12, 0.2), total=(0.5, 0.54)))
    assert result.converged, result.message
    return result


def test_a_hop_with_a_free_flight_chooses_its_duration_and_verifies():
    """The solver moves the flight within its range and the total within its bound; the result's times
    and durations are the ones it found, and the verifier, reading those times, passes the plan."""
    result = free_flight_hop()
    stance, flight, landing = result.phase_durations
    assert stance == pytest.approx(0.2) and landing == pytest.approx(0.2)
    slack = 8e-8  # Ipopt relaxes each of the flight's 8 step bounds by 1e-8 (bound_relax_factor)
    assert 0.12 - slack <= flight <= 0.2 + slack and 0.5 - slack <= stance + flight + landing <= 0.54 + slack
    assert result.times[-1] == pytest.approx(stance + flight + landing)
    assert np.allclose(np.diff(result.times)[10:18], flight / 8)
    report = lietraj.verify(result, go2())
    assert report["passed"], report["failed"]
    nominal = Result(**{**vars(result), "times": hop(0.16).times})  # the same arrays on the nominal clock
    if abs(flight - 0.16) > 1e-3:
        assert not lietraj.verify(nominal, go2())["passed"]


def test_a_refined_grid_starts_from_the_durations_found():
    """Warm-starting the same problem from its solution keeps the durations it found, and the node times."""
    result = free_flight_hop()
    t = Transcription(hop((0.12, 0.2), total=(0.5, 0.54)))
    guess = guess_from_trajectory(t.layout, result)
    assert guess[t.layout.step_idx] == pytest.approx([result.phase_durations[1] / 8] * 8)
    assert np.allclose(guess[t.layout.vel_idx], result.v)


def test_bad_ranges_are_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="0 < lower < upper"):
        hop((0.2, 0.1))
    with pytest.raises(ValueError, match=r"total_duration \[1, 2\] s cannot be met: the phases last 0.52 to 0.6 s"):
        hop((0.12, 0.2), total=(1.0, 2.0))
    path = tmp_path / "jump.toml"
    text = lietraj.tasks.task_path("big-jump").read_text()
    path.write_text(text.replace("contacts = []\nduration = 0.3", "contacts = []\nduration = [0.3]"))
    with pytest.raises(ValueError, match=r"phases\[1\].duration must be a number or a list \[lower, upper\]"):
        read_task(path)
    path.write_text(text.replace("contacts = []\nduration = 0.3", "contacts = []\nduration = [0.4, 0.2]"))
    with pytest.raises(ValueError, match="lower bound must be below its upper"):
        read_task(path)
    with pytest.raises(ValueError, match="free_durations must be a fraction"):
        load_problem("big-jump", free_durations=1.5)


def test_a_task_file_range_and_free_durations():
    """``duration = [lower, upper]`` in a task file, and ``free_durations`` freeing every phase by a fraction."""
    problem = load_problem("big-jump", free_durations=0.3)
    fixed = load_problem("big-jump")
    assert problem.n_nodes == fixed.n_nodes and len(problem.free_durations) == len(problem.phase_intervals)
    assert np.allclose(problem.nominal_durations, fixed.phase_durations(fixed.steps))
    durations = fixed.phase_durations(fixed.steps)
    assert np.allclose([f.lower for f in problem.free_durations], 0.7 * durations)
    assert np.allclose([f.upper for f in problem.free_durations], 1.3 * durations)
