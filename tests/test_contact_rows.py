"""contact_rows = independent: a flat foot's dependent contact rows dropped, the motion's constraints kept.

The FD tests of ``no_turn`` are the registry's (test_constraints, test_transcription); here: that the
rows dropped are the dependent ones (the equality Jacobian's dependent rows no longer grow with the
horizon), the rows a flat foot keeps, and that the study's files keep every row.
"""

from __future__ import annotations

import numpy as np
import pytest
from cases import random_state, robot

from lietraj import Formulation, Phase, build_problem, run_task, solve, summary
from lietraj.formulation import INDEPENDENT_ROWS_FROM_NODES, resolve_contact_rows
from lietraj.cli import main
from lietraj.tasks import STUDY_TASKS, load_problem
from lietraj.transcription import Transcription


def equality_jacobian(problem, seed: int) -> tuple[np.ndarray, int]:
    """The dense Jacobian of the equality rows at a random state near the stance, and its row count."""
    t = Transcription(problem)
    z = random_state(t, seed, 0.05)
    equal = t.constraint_lower == t.constraint_upper
    jacobian = t.pattern.csr(t.jacobian(z)).toarray()[equal]
    lower, upper = t.variable_bounds()
    free = lower < upper  # fixed variables are no unknowns of the KKT system
    return jacobian[:, free], int(equal.sum())


def dependent_rows(problem) -> int:
    """How many of the equality rows depend on the others (rows minus rank)."""
    jacobian, rows = equality_jacobian(problem, 3)
    return rows - int(np.linalg.matrix_rank(jacobian))


@pytest.mark.parametrize("robot_name", ["g1", "talos"])
def test_independent_rows_leave_no_dependent_row_per_node(robot_name):
    """Two feet of four corners standing: under ``all`` each node adds 2 x 6 dependent rows (a rigid
    foot's placement has 6 freedoms, its corners 12 rows); under ``independent`` none (what is left
    comes from the fixed start and target, the same for any horizon)."""
    r = robot(robot_name)
    feet = ("left_foot", "right_foot")
    counts = {form: [dependent_rows(build_problem(r, "se3", [Phase(feet, duration)], h=0.05,
                                                  formulation=Formulation(contact_rows=form)))
                     for duration in (0.1, 0.2)] for form in ("all", "independent")}
    assert counts["all"][1] - counts["all"][0] == 2 * 2 * 6
    assert counts["independent"][1] == counts["independent"][0]
    assert counts["independent"][0] < counts["all"][0]


def test_independent_rows_per_flat_foot():
    """A four-corner foot per interval in contact: one point's two slip rows and one turn row; three heights."""
    r = robot("g1")
    problem = build_problem(r, "se3", [Phase(("left_foot", "right_foot"), 0.1)], h=0.05,
                            formulation=Formulation(contact_rows="independent"))
    t = Transcription(problem)
    intervals, feet = problem.n_nodes - 1, 2
    assert len(t.rows_of("no_slip")) == intervals * feet
    assert len(t.rows_of("no_turn")) == intervals * feet
    assert t.layout.height_implied.sum() == problem.n_nodes * feet  # one corner of four per foot


def test_a_phase_on_part_of_a_foot_keeps_the_rows_of_the_points_down():
    """A flip's lead holds a flat foot's heel corners alone: under ``independent`` they keep one point's slip rows and a
    turn row per interval (not the whole foot's roles, whose first corner is in the air), so that the motion keeps
    the freedoms it has under ``all`` (unknowns less the rank: with the foot's roles the heels slid, 6 more), and one
    height is implied per foot on four corners only."""
    r = robot("g1")
    heels = tuple(f"{side}_foot_contact_{i}" for side in ("left", "right") for i in (2, 3))
    phases = [Phase(("left_foot", "right_foot"), 0.1), Phase(heels, 0.1)]
    freedoms = {}
    for form in ("all", "independent"):
        problem = build_problem(r, "se3", phases, h=0.05, formulation=Formulation(contact_rows=form))
        jacobian = equality_jacobian(problem, 3)[0]
        freedoms[form] = jacobian.shape[1] - int(np.linalg.matrix_rank(jacobian))
    t = Transcription(problem)
    assert freedoms["independent"] == freedoms["all"]
    assert len(t.rows_of("no_slip")) == len(t.rows_of("no_turn")) == 4 * 2  # four intervals, two feet
    assert t.layout.height_implied.sum() == 2 * 2  # the first two nodes: all four corners down


def test_study_tasks_keep_every_contact_row():
    for task in STUDY_TASKS:
        assert load_problem(task).formulation.contact_rows == "all"
        assert load_problem(task, h=0.0125).contact_rows == "all"  # pinned: also at a long horizon


def test_auto_rows_are_all_below_the_threshold_and_independent_from_it():
    """The default, ``auto``: ``all`` on a short horizon, ``independent`` from INDEPENDENT_ROWS_FROM_NODES nodes on,
    and the NLP is the resolved form's (the same rows as asking for it)."""
    r = robot("g1")
    feet = ("left_foot", "right_foot")
    h = 0.01
    for n_nodes, form in ((INDEPENDENT_ROWS_FROM_NODES - 1, "all"), (INDEPENDENT_ROWS_FROM_NODES, "independent")):
        problem = build_problem(r, "se3", [Phase(feet, h * (n_nodes - 1))], h=h)
        assert (problem.n_nodes, problem.formulation.contact_rows, problem.contact_rows) == (n_nodes, "auto", form)
        asked = problem.with_formulation(contact_rows=form)
        assert np.array_equal(Transcription(problem).constraint_lower, Transcription(asked).constraint_lower)
        assert Transcription(problem).n_constraints == Transcription(asked).n_constraints
    assert resolve_contact_rows("all", 10_000) == "all"
    assert resolve_contact_rows("independent", 2) == "independent"


def test_result_records_the_resolved_contact_rows():
    """result.options names the rows the NLP had, so that the run can be rebuilt whatever the threshold becomes."""
    r = robot("go2")
    problem = build_problem(r, "se3", [Phase(tuple(r.contact_groups), 0.1)], h=0.05)
    result = solve(problem, max_iter=1, verify=False)
    assert problem.formulation.contact_rows == "auto"
    assert result.options["contact_rows"] == "all"


def test_contact_rows_form_is_validated():
    r = robot("go2")
    with pytest.raises(ValueError, match="contact_rows must be one of"):
        build_problem(r, "se3", [Phase(tuple(r.contact_groups), 0.05)], h=0.05, formulation=Formulation(contact_rows="some"))


G1_STAND = 'robot = "g1"\nh = 0.05\ncontact_rows = "all"\n[[phases]]\ncontacts = ["left_foot", "right_foot"]\nduration = 0.1\n'


def test_load_problem_and_run_task_replace_the_files_contact_rows(tmp_path):
    """``contact_rows`` is an override like the other forms: it changes the NLP's rows, and result.options and the
    summary record it (the file's form without it)."""
    path = tmp_path / "stand.toml"
    path.write_text(G1_STAND)
    kept, replaced = load_problem(path), load_problem(path, contact_rows="independent")
    assert (kept.contact_rows, replaced.formulation) == ("all", Formulation(contact_rows="independent"))
    assert not Transcription(kept).rows_of("no_turn") and Transcription(replaced).rows_of("no_turn")
    with pytest.raises(ValueError, match="stand.toml: contact_rows must be one of auto, all, independent, got 'some'"):
        load_problem(path, contact_rows="some")
    result = run_task(path, contact_rows="independent", max_iter=1)
    assert result.options["contact_rows"] == summary(result)["contact_rows"] == "independent"
    assert run_task(path, max_iter=1).options["contact_rows"] == "all"


def test_solve_command_takes_contact_rows(tmp_path, monkeypatch):
    """``lietraj solve --contact-rows`` reaches run_task (and a bad form stops with argparse's usage error)."""
    import lietraj.run

    path = tmp_path / "stand.toml"
    path.write_text(G1_STAND)
    asked = {}

    def stop(*args, **kwargs):
        asked.update(kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(lietraj.run, "run_task", stop)
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet", "--contact-rows", "independent"]) == 130
    assert asked["contact_rows"] == "independent"
    with pytest.raises(SystemExit):
        main(["solve", str(path), "--contact-rows", "some"])
