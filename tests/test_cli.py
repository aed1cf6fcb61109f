"""`lietraj solve` and `lietraj verify` from the command line: exit codes, bad input first, whole files."""

from __future__ import annotations

import argparse
import dataclasses
import json
import re

import numpy as np
import pytest

import lietraj
import lietraj.io
import lietraj.io.results
import lietraj.robots
import lietraj.run
import lietraj.tasks
from lietraj.cli import EXIT_CODES, FLIGHT_CHECKS, SOLVE_EXITS, UNITS, VERIFY_EXITS, build_parser, main, verdict_line
from lietraj.io import save_result
from lietraj.verify import DRIFT_THRESHOLD, FIGURES, TOLERANCES

HOP_TOML = """robot = "go2"
h = 0.02
target_displacement = [0.1, 0.0, {dz}]
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 0.2
[[phases]]
contacts = []
duration = 0.16
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 0.2
"""


@pytest.fixture
def task(tmp_path):
    path = tmp_path / "hop.toml"
    path.write_text(HOP_TOML.format(dz=0.0))
    return path


@pytest.fixture
def no_solve(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the solve must not start on bad input")

    monkeypatch.setattr(lietraj.run, "run_task", refuse)


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(
    "extra, message",
    [(["--max-iter", "0"], "--max-iter must be at least 1"),
     (["--ipopt", "no_such_option=3"], "Ipopt rejects option no_such_option"),
     (["--ipopt", "linear_solver=nope"], "Ipopt rejects option linear_solver = 'nope'"),
     (["--ipopt", "tol=-1"], "Ipopt rejects option tol"),
     (["--ipopt", "tol"], "an Ipopt option is KEY=VALUE"),
     (["--refine", "-1"], "--refine must be at least 0"), (["--h", "-0.02"], "the step h must be > 0"),
     (["--h", "0.03"], "phase 0 lasts 0.2 s, not a whole number of steps h = 0.03 s"),
     (["--warm-start", "missing.npz"], "no trajectory file at missing.npz")],
)
def test_bad_options_stop_before_the_solve(task, tmp_path, no_solve, capsys, extra, message):
    assert main(["solve", str(task), "--out", str(tmp_path / "out"), "--quiet", *extra]) == 2
    assert message in one_line(capsys)
    assert not (tmp_path / "out" / "result.npz").exists()


def test_warm_start_of_another_duration_stops_before_the_solve(go2_hop, tmp_path, no_solve, capsys):
    longer = tmp_path / "longer.toml"
    longer.write_text(HOP_TOML.format(dz=0.0).replace("duration = 0.16", "duration = 0.2"))
    save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["solve", str(longer), "--out", str(tmp_path / "out"), "--warm-start", str(tmp_path / "hop.npz")]) == 2
    assert "the warm-start trajectory lasts 0.56 s; the problem lasts 0.6 s" in one_line(capsys)


def test_refined_solve_reports_each_level(task, tmp_path, capsys):
    """--refine 1 solves the hop at h = 0.02 and again at 0.01 from that solution: the finer grid's
    result, both levels in the summary."""
    assert main(["solve", str(task), "--out", str(tmp_path / "out"), "--no-viz", "--quiet", "--refine", "1"]) == 0
    record = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [level["h"] for level in record["refinement"]] == [0.02, 0.01] and record["n_nodes"] == 57
    assert all(level["converged"] for level in record["refinement"])
    assert "grid refinement: h 0.02 s (" in capsys.readouterr().out


def test_unwritable_out_stops_before_the_solve(task, tmp_path, no_solve, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["solve", str(task), "--out", str(blocker / "out")]) == 2
    assert f"cannot write the outputs to {blocker / 'out'}" in one_line(capsys)


def test_target_below_the_ground_stops_before_the_solve(tmp_path, no_solve, capsys):
    sunk = tmp_path / "sunk.toml"
    sunk.write_text(HOP_TOML.format(dz=-0.4))
    assert main(["solve", str(sunk), "--out", str(tmp_path / "out")]) == 2
    line = one_line(capsys)
    assert "the target pose puts" in line and "below the ground" in line


@pytest.mark.parametrize("change, message", [
    (("contacts = [\"FL_foot\", \"FR_foot\"", "contacts = [\"FL_foot\", \"FL_foot\""), "phase 0 lists contact group(s) or point(s) ['FL_foot'] more than once"),
    (("[[phases]]", "[joint_limits]\n\"root_joint\" = { velocity = 3.0 }\n[[phases]]"), "matches only the floating base 'root_joint'"),
])
def test_a_group_twice_or_the_root_s_limits_stop_before_the_solve(tmp_path, no_solve, capsys, change, message):
    """A group listed twice in a phase (a typo for another: the Go2 would stand on three feet) and a limit on
    the floating base are bad input: one line, exit 2, nothing written."""
    path = tmp_path / "typo.toml"
    path.write_text(HOP_TOML.format(dz=0.0).replace(*change, 1))
    assert main(["solve", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in one_line(capsys)
    assert not (tmp_path / "out" / "result.npz").exists()


def test_check_prints_the_solve_s_size_without_solving(go2_hop, task, no_solve, capsys):
    """`lietraj check` builds the same NLP as the solve of the same hop (tests/conftest.py's): its size is
    the one the solve recorded, and no solve starts."""
    assert main(["check", str(task)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1] == (f"size: {go2_hop.n_nodes} nodes, {go2_hop.n_variables} variables, {go2_hop.n_constraints} constraint rows, "
                      f"{go2_hop.jac_nnz} Jacobian non-zeros")
    assert out[-1] == "verdict: done (the task builds its problem), exit 0" and not any(line.startswith("warning") for line in out)
    assert main(["check", str(task), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["constraint_rows"] == sum(record["rows"].values()) == go2_hop.n_constraints and record["warnings"] == []


def test_check_warns_of_angles_in_degrees_and_stops_on_errors(task, no_solve, capsys):
    text = task.read_text()
    task.write_text(text.replace("[[phases]]", "target_yaw = 90\n[joint_limits]\n\"*_calf_joint\" = { lower = -150.0 }\n[[phases]]", 1))
    assert main(["check", str(task)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line for line in out if line.startswith("warning")] == [
        "warning: target_yaw = 90 rad is 14.3 turns: in degrees? (90 deg = 1.5708 rad)",
        "warning: joint_limits.*_calf_joint.lower = -150 rad is 23.9 turns: in degrees? (-150 deg = -2.6180 rad)"]
    assert out[-1] == "verdict: done (the task builds its problem; 2 warnings), exit 0"
    task.write_text(text.replace("[[phases]]", "target_yaw = 1.5707963267948966\n[[phases]]", 1))
    assert main(["check", str(task)]) == 0  # 90 degrees in rad
    out = capsys.readouterr().out
    assert "warning" not in out and out.endswith("(the task builds its problem), exit 0\n")
    task.write_text(text.replace('"FR_foot"', '"FL_foot"', 1))
    assert main(["check", str(task)]) == 2
    assert "phase 0 lists contact group(s) or point(s) ['FL_foot'] more than once" in one_line(capsys)
    assert main(["check", str(task.with_name("none.toml"))]) == 2
    assert "no task file" in one_line(capsys)


def fake_run(monkeypatch, result):
    monkeypatch.setattr(lietraj.run, "run_task", lambda *args, **kwargs: result)


@pytest.mark.parametrize(
    "change, code",
    [({}, 0), ({"converged": False, "status": -1, "message": "Maximum Number of Iterations Exceeded."}, 1),
     ({"task_done": False}, 3), ({"verify": {"passed": False, "failed": ["ballistic_flight"]}}, 4),
     ({"interrupted": True}, 130)],
)
def test_exit_code_says_why_and_outputs_are_written(go2_hop, task, tmp_path, monkeypatch, capsys, change, code):
    result = dataclasses.replace(go2_hop, **change)
    fake_run(monkeypatch, result)
    out = tmp_path / "out"
    assert main(["solve", str(task), "--out", str(out), "--no-viz", "--quiet"]) == code
    assert (out / "result.npz").is_file() and json.loads((out / "summary.json").read_text())["task"] == "hop"
    captured = capsys.readouterr()
    last = captured.out.strip().splitlines()[-1]
    assert last == verdict_line(code, SOLVE_EXITS[code]) and last.endswith(f", exit {code}")
    err = captured.err.strip().splitlines()
    if code == 0:
        assert err == []
    else:
        assert len(err) == 1 and err[0].startswith(f"lietraj: {EXIT_CODES[code]}: ")
    if code == 4:
        assert "ballistic_flight" in err[0]


def test_a_real_solve_that_stops_early_exits_1(task, tmp_path, capsys):
    assert main(["solve", str(task), "--out", str(tmp_path / "out"), "--no-viz", "--quiet", "--max-iter", "1"]) == 1
    assert "not converged: Ipopt status -1" in capsys.readouterr().err
    assert (tmp_path / "out" / "result.npz").is_file()


def test_ctrl_c_while_writing_leaves_no_partial_file(go2_hop, task, tmp_path, monkeypatch, capsys):
    fake_run(monkeypatch, go2_hop)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lietraj.io.results.np, "savez_compressed", interrupted)
    out = tmp_path / "out"
    assert main(["solve", str(task), "--out", str(out), "--no-viz", "--quiet"]) == 130
    assert one_line(capsys) == "lietraj: interrupted"
    assert list(out.iterdir()) == []  # no result.npz, no temporary file


def test_ctrl_c_during_set_up_exits_130_without_traceback(task, tmp_path, monkeypatch, no_solve, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(lietraj.tasks, "load_problem", interrupted)
    assert main(["solve", str(task), "--out", str(tmp_path / "out")]) == 130
    assert one_line(capsys) == "lietraj: interrupted"


@pytest.mark.parametrize("form", ["csv", "json"])
def test_export_then_verify_round_trip(go2_hop, tmp_path, capsys, form):
    saved = tmp_path / "result.npz"
    save_result(go2_hop, saved)
    assert main(["verify", str(saved)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"verdict: done ({VERIFY_EXITS[0]}), exit 0"
    exported = tmp_path / f"trajectory.{form}"
    assert main(["export", str(saved), f"--{form}", str(exported)]) == 0
    capsys.readouterr()
    assert main(["verify", str(exported), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and report["not_checked"] == ["position_mismatch"]  # the trajectory layout has no positions
    assert report["target_position"] == pytest.approx(go2_hop.verify["target_position"], abs=1e-12)


def test_verify_of_a_csv_with_a_dropped_column_names_it(go2_hop, tmp_path, capsys):
    path = lietraj.io.export_csv(go2_hop, tmp_path / "trajectory.csv")
    path.write_text(path.read_text().replace(",q_FR_calf_joint,", ",", 1))  # the header only: the rows keep their values
    assert main(["verify", str(path)]) == 2
    assert one_line(capsys) == f"lietraj: error: {path} is not a readable trajectory: missing column(s) q_FR_calf_joint"


def test_verify_names_the_failed_check(go2_hop, tmp_path, capsys):
    pulling = dataclasses.replace(go2_hop, forces=go2_hop.forces.copy())
    pulling.forces[3, 0] = (0.0, 0.0, -20.0)
    path = tmp_path / "pulling.json"
    lietraj.io.export_json(pulling, path)
    assert main(["verify", str(path)]) == 4
    captured = capsys.readouterr()
    assert "friction_excess" in captured.err and "FAILED" in captured.out
    last = captured.out.strip().splitlines()[-1]
    assert last.startswith("verdict: verification failed (failed ") and "friction_excess" in last and last.endswith(", exit 4")


def test_verify_with_a_urdf_and_contact_frames(go2_hop, tmp_path, capsys):
    """Another planner's robot: the URDF, the contact points rebuilt from the frames the file keeps."""
    path = tmp_path / "trajectory.csv"
    lietraj.io.export_csv(dataclasses.replace(go2_hop, robot="my-dog", robot_urdf=None, robot_spec=None), path, robot=lietraj.robots.load_robot("go2"))
    assert main(["verify", str(path)]) == 2  # not a study robot, and no URDF kept or given
    assert "give --robot or --urdf" in one_line(capsys)
    assert main(["verify", str(path), "--urdf", go2_hop.robot_urdf]) == 0
    assert main(["verify", str(path), "--urdf", go2_hop.robot_urdf, "--contact-frames", "FL_foot,FR_foot,RL_foot,RR_foot"]) == 2
    assert "no contact frames" in capsys.readouterr().err
    np.testing.assert_equal(go2_hop.contact_names, ("FL_contact", "FR_contact", "RL_contact", "RR_contact"))


@pytest.mark.parametrize("form", ["csv", "json"])
def test_exported_trajectory_keeps_the_joint_limit_overrides(go2_hop, tmp_path, form):
    """A plan made with overridden limits is verified against them after an export, not against the URDF's."""
    planned = dataclasses.replace(go2_hop, joint_limits={"*_calf_joint": {"effort": 40.0}})
    path = tmp_path / f"trajectory.{form}"
    (lietraj.io.export_csv if form == "csv" else lietraj.io.export_json)(planned, path)
    loaded = lietraj.io.load_trajectory(path)
    assert loaded.joint_limits == planned.joint_limits
    model = lietraj.robots.robot_of(loaded).model
    assert model.effortLimit[model.joints[model.getJointId("FL_calf_joint")].idx_v] == 40.0


def test_tasks_lists_the_study_apart_from_the_examples_with_their_dynamics(capsys):
    assert main(["tasks"]) == 0
    study, examples = capsys.readouterr().out.strip().split("\n\n")
    assert study.splitlines()[0] == "The study's six tasks (the paper's; their settings: docs/study-settings.md):" and examples.splitlines()[0] == "Other examples:"
    study_rows = {line.split()[0]: line.split() for line in study.splitlines()[2:]}
    example_rows = {line.split()[0]: line.split() for line in examples.splitlines()[2:]}
    assert tuple(study_rows) == lietraj.tasks.STUDY_TASKS
    assert sorted(example_rows) == sorted(set(lietraj.tasks.available_tasks()) - set(lietraj.tasks.STUDY_TASKS))
    assert study_rows["backflip"][4] == "node" and example_rows["go2-gap-jump"][4] == "average"
    assert "go2-sideflip-smooth" in example_rows


def parsers(parser: argparse.ArgumentParser, name: str = "lietraj"):
    """(command, parser) of the lietraj command and of every sub-command, depth first."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help for choice in action._choices_actions}
            for command, sub in action.choices.items():
                assert helps.get(command), f"{name} {command} has no help line"
                yield from parsers(sub, f"{name} {command}")


def test_help_is_plain_text_with_a_help_for_every_argument():
    commands = dict(parsers(build_parser()))
    assert {"lietraj solve", "lietraj verify", "lietraj export", "lietraj study noise"} <= set(commands)
    for name, parser in commands.items():
        for action in parser._actions:
            if not isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                assert action.help, f"{name}: {action.option_strings or action.dest} has no help"
        text = parser.format_help()
        markup = re.findall(r"`|:(?:data|func|mod|class|meth|attr):", text)
        assert not markup, f"{name} --help has reST markup {markup}"


@pytest.mark.parametrize("command, meanings", [("solve", SOLVE_EXITS), ("verify", VERIFY_EXITS)])
def test_solve_and_verify_help_list_their_exit_codes(command, meanings, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    for code, why in meanings.items():
        assert f"  {code:<4} {EXIT_CODES[code]}: {why}" in text
    assert set(SOLVE_EXITS) == set(EXIT_CODES) and set(VERIFY_EXITS) < set(EXIT_CODES)


def test_version(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"lietraj {lietraj.__version__}"


def test_json_prints_on_standard_output_in_verify_and_export(go2_hop, tmp_path, capsys):
    """--json alone prints JSON and nothing else; export's --json FILE (its earlier form) writes the same JSON."""
    saved = tmp_path / "result.npz"
    save_result(go2_hop, saved)
    capsys.readouterr()
    assert main(["export", str(saved), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert main(["export", str(saved), "--json", str(tmp_path / "t.json"), "--csv"]) == 0
    captured = capsys.readouterr()
    assert json.loads((tmp_path / "t.json").read_text()) == printed
    assert captured.out.startswith("# format = ") and captured.err.strip() == f"wrote {tmp_path / 't.json'}"
    assert main(["verify", str(saved), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["passed"] is True
    assert main(["export", str(saved), "--json", "--csv"]) == 2
    assert "only one of --csv and --json" in one_line(capsys)


def table_lines(text: str) -> dict[str, str]:
    return {line.split()[0]: line for line in text.splitlines() if line.startswith("  ")}


def test_verify_table_has_units_and_n_a_where_a_check_does_not_apply(go2_hop, tmp_path, capsys):
    """Every figure has its unit; a motion without a flight phase shows its flight checks as n/a, not ok."""
    assert set(TOLERANCES) | set(DRIFT_THRESHOLD) | set(FIGURES) <= set(UNITS)
    save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["verify", str(tmp_path / "hop.npz")]) == 0
    lines = table_lines(capsys.readouterr().out)
    for key in [*TOLERANCES, *DRIFT_THRESHOLD, *FIGURES]:
        value, unit = re.match(rf"  {key} +(\S+) (.{{10}})", lines[key]).groups()
        assert unit.strip() == UNITS[key] and float(value) >= 0
    assert all(lines[key].endswith("ok") for key in TOLERANCES)
    grounded = dataclasses.replace(go2_hop, in_contact=np.ones_like(go2_hop.in_contact))  # no node in flight
    lietraj.io.export_json(grounded, tmp_path / "grounded.json")
    main(["verify", str(tmp_path / "grounded.json")])
    lines = table_lines(capsys.readouterr().out)
    assert all("n/a (no flight phase)" in lines[key] and " ok" not in lines[key] for key in FLIGHT_CHECKS)
    assert not any("n/a" in lines[key] for key in TOLERANCES if key not in FLIGHT_CHECKS)


def test_simulate_help_describes_the_command_and_its_exit_codes(capsys):
    """`lietraj simulate --help`: what it does and the exit codes, 5 for not executed as in solve --simulate."""
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = capsys.readouterr().out
    assert "Run a plan in MuJoCo" in text and "exit codes" in text
    assert "  5    not executed: fell" in text and "  2    bad input: " in text


def test_the_summary_names_the_joint_limits_a_run_had(go2_hop):
    """No [joint_limits]: the URDF's, said so (not "the task file's overrides"); with some, their keys; --stock-limits;
    the rate bounds where the run had them."""
    import dataclasses

    from lietraj.run import summary
    from lietraj.verdicts import format_summary

    formulation_line = format_summary(summary(go2_hop)).splitlines()[1]
    assert formulation_line.endswith("average dynamics, euler integration, force bound norm, all contact rows, the URDF's joint limits")
    limited = dataclasses.replace(go2_hop, joint_limits={"*_calf_joint": {"velocity": 20.0}})
    record = summary(limited)
    assert record["joint_limit_overrides"] == ["*_calf_joint"]
    assert "the URDF's joint limits with the task file's [joint_limits] for *_calf_joint" in format_summary(record)
    assert "(--stock-limits)" in format_summary({**record, "stock_limits": True})
    assert summary(go2_hop)["force_rate"] is None and summary(go2_hop)["torque_rate"] is None  # the hop bounds neither
    rated = dataclasses.replace(go2_hop, options={**go2_hop.options, "force_rate": 20.0, "torque_rate": 10.0})
    assert format_summary(summary(rated)).splitlines()[1].endswith(
        "the URDF's joint limits; force rate 20 N per node step, torque rate 10 effort limits per second")


def test_the_cli_starts_without_mujoco_or_scipy_interpolate():
    """Building every parser and loading a task load neither MuJoCo (a simulation does) nor scipy.interpolate (a
    height map does): together 0.5 s of every command's start-up."""
    import subprocess
    import sys

    code = ("import sys; from lietraj.cli import build_parser; from lietraj.tasks import load_problem; build_parser(); "
            "load_problem('go2-sideflip-verified'); print(sorted(m for m in ('mujoco', 'scipy.interpolate') if m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"
