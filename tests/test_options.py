"""The option objects (lietraj.formulation: Target, Costs, Formulation): their checks, one set of defaults for
Python and task files, and the keyword-only step of build_problem."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pinocchio as pin
import pytest

from lietraj import Costs, Formulation, HintSpec, Phase, ProblemSpec, Target, build_problem, load_robot
from lietraj.flip import flip_clearance
from lietraj.tasks import TaskSpec, load_problem, read_task

MINIMAL = 'robot = "tiny"\nh = 0.05\n[[phases]]\ncontacts = ["left_foot", "right_foot"]\nduration = 0.1\n'


@pytest.mark.parametrize("make, message", [
    (lambda: Formulation(dynamics="rk4"), "dynamics must be one of node, average, got 'rk4'"),
    (lambda: Formulation(force_bound="cubic"), "force_bound must be one of norm, scaled, squared"),
    (lambda: Formulation(integration="trapezoid"), 'set dynamics = "node"'),
    (lambda: Costs(w_q=-1.0), "w_q must be a number >= 0, got -1.0"),
    (lambda: Costs(w_a=float("nan")), "w_a must be a number >= 0"),
    (lambda: Costs(w_a="1e-4"), "w_a must be a number >= 0, got '1e-4'"),
    (lambda: Target((0.1, 0.0)), "target displacement must be 3 finite numbers"),
    (lambda: Target(rotation=2 * np.eye(3)), "target rotation must be a 3 x 3 rotation matrix"),
    (lambda: Target(rotation=np.diag([1.0, 1.0, -1.0])), "target rotation must be a 3 x 3 rotation matrix"),
])
def test_each_object_checks_its_values(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_the_objects_are_frozen_values():
    turn = pin.rpy.rpyToMatrix(0.0, 0.0, 0.3)
    assert Target(np.array([0.1, 0, 0]), turn) == Target((0.1, 0.0, 0.0), turn.tolist())
    assert hash(Target(rotation=turn)) == hash(Target(rotation=turn)) and Costs(1, 0) == Costs(1.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        Formulation().dynamics = "node"


def test_a_task_file_without_a_key_gets_the_python_default(tmp_path):
    """Every build_problem default a task file's key maps onto is the one read_task gives when the key is
    absent, and the file's problem is build_problem's with those defaults."""
    path = tmp_path / "stand.toml"
    path.write_text(MINIMAL)
    spec = read_task(path)
    defaults = {name: p.default for name, p in inspect.signature(build_problem).parameters.items() if p.default is not p.empty}
    shared = [f.name for f in dataclasses.fields(TaskSpec) if f.name in defaults and f.name != "name"]  # (the file's stem)
    assert {"target", "costs", "formulation", "force_rate", "body_clearance", "terrain"} <= set(shared)
    for name in shared:
        assert getattr(spec, name) == defaults[name], name
    tiny = load_robot("tiny")
    ours, theirs = load_problem(path), build_problem(tiny, "se3", [Phase(("left_foot", "right_foot"), 0.1)], h=0.05)
    for field in dataclasses.fields(ours):
        if field.name not in ("name", "robot", "representation"):
            np.testing.assert_equal(getattr(ours, field.name), getattr(theirs, field.name), err_msg=field.name)


def test_a_hint_without_axis_or_ramp_gets_hint_specs_defaults(tmp_path):
    path = tmp_path / "hint.toml"
    path.write_text(MINIMAL + "[orientation_hint]\nphase = 0\nangle = 0.5\n")
    assert read_task(path).hint == HintSpec(0, 0.5)


def test_task_file_errors_come_from_the_objects_with_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    for line, message in (("w_q = -1", "bad.toml: w_q must be a number >= 0"), ('w_a = "1"', "bad.toml: w_a must be a number, got '1'$"), ('dynamics = "rk4"', "bad.toml: dynamics must be one of"),
                          ('integration = "trapezoid"', 'bad.toml: integration = "trapezoid" .* set dynamics = "node"')):
        path.write_text(line + "\n" + MINIMAL)
        with pytest.raises(ValueError, match=message) as error:
            read_task(path)
        assert str(error.value).count("bad.toml") == 1, error.value
    path.write_text('dynamics = "node"\n' + MINIMAL)
    assert load_problem(path, integration="trapezoid").formulation == Formulation(dynamics="node", integration="trapezoid")


def test_the_step_is_a_keyword_and_the_old_flat_keywords_are_gone():
    tiny = load_robot("tiny")
    phases = [Phase(("left_foot", "right_foot"), 0.1)]
    with pytest.raises(TypeError, match="positional argument"):
        build_problem(tiny, "se3", 0.05, phases)
    with pytest.raises(TypeError, match="phases must be a list of Phase .*keyword h="):
        build_problem(tiny, "se3", 0.05, h=0.05)
    with pytest.raises(TypeError, match="unexpected keyword argument 'w_q'"):
        build_problem(tiny, "se3", phases, h=0.05, w_q=1.0)
    problem = build_problem(tiny, "se3", phases, h=0.05, costs=Costs(w_q=1.0), formulation=Formulation(dynamics="node"))
    assert problem.costs.w_q == 1.0 and problem.formulation.dynamics == "node"


def test_one_spec_for_the_task_file_build_problem_and_problem(tmp_path):
    """ProblemSpec's fields are the one list: a task file's spec and a problem are ProblemSpecs, and
    build_problem's keywords (as help() shows them) are its fields with its defaults, plus start_q."""
    spec_fields = {f.name: f.default for f in dataclasses.fields(ProblemSpec)}
    keywords = {name: p.default for name, p in inspect.signature(build_problem).parameters.items() if p.kind is p.KEYWORD_ONLY}
    assert keywords.pop("start_q") is None and keywords.pop("h") is inspect.Parameter.empty
    assert keywords == {name: default for name, default in spec_fields.items() if name not in ("phases", "h")}
    path = tmp_path / "stand.toml"
    path.write_text("limit_share = 0.8\nw_a = 1e-4\n" + MINIMAL)
    spec, problem = read_task(path), load_problem(path)
    assert isinstance(spec, ProblemSpec) and isinstance(problem, ProblemSpec)
    assert problem.options() == spec.options() and problem.limit_share == 0.8 and problem.costs == Costs(w_a=1e-4)


@pytest.mark.parametrize("options, error, message", [
    ({"h": 0.0}, ValueError, "time step h must be positive, got 0.0"),
    ({"limit_share": 1.5}, ValueError, r"limit_share must be in \(0, 1\], got 1.5"),
    ({"friction_share": 0.0}, ValueError, r"friction_share must be in \(0, 1\], got 0.0"),
    ({"max_iter": 0}, ValueError, "max_iter must be a whole number of at least 1, got 0"),
    ({"max_iter": 2.5}, ValueError, "max_iter must be a whole number of at least 1, got 2.5"),
    ({"controller": "auto"}, ValueError, "controller must be one of track, balance, lqr, lqr-balance, got 'auto'"),
    ({"controller": "pd"}, ValueError, "controller must be one of track, balance, lqr, lqr-balance, got 'pd'"),
    ({"force_rate": -1.0}, ValueError, "force_rate must be positive"),
    ({"torque_rate": float("inf")}, ValueError, r"torque_rate must be positive \(effort limits per second\) or None, got inf"),
    ({"hint": HintSpec(2, 1.0)}, ValueError, r"orientation hint phase 2 does not exist \(phases 0..0\)"),
    ({"body_clearance": "yes"}, ValueError, "body_clearance must be true, false or a list of joint-name patterns"),
    ({"costs": {"w_a": 1e-4}}, TypeError, "costs must be a Costs, got"),
    ({"total_duration": (1.0, 2.0)}, ValueError, r"total_duration \[1, 2\] s cannot be met"),
])
def test_the_spec_checks_each_option(options, error, message):
    with pytest.raises(error, match=message):
        ProblemSpec(**{"phases": [Phase(("left_foot",), 0.1)], "h": 0.05, **options})


def test_a_spec_error_in_a_task_file_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("limit_share = 1.5\n" + MINIMAL)
    with pytest.raises(ValueError, match=r"bad.toml: limit_share must be in \(0, 1\], got 1.5"):
        read_task(path)


def test_body_clearance_none_is_the_flips_choice():
    """None (a [flip] file without the key) keeps the joints flip_clearance picks for the robot, in Python too."""
    go2 = load_robot("go2")
    problem = build_problem(go2, "se3", [Phase(tuple(go2.contact_groups), 0.1)], h=0.05, body_clearance=None)
    assert problem.clearance_points == go2.joint_origin_points(flip_clearance(go2)) and problem.clearance_points


def test_a_task_files_max_iter_limits_its_solve_and_a_solves_own_wins(tmp_path):
    """``max_iter`` in the file: Ipopt stops there; ``solve(..., max_iter=N)`` overrides it."""
    import lietraj

    path = tmp_path / "stand.toml"
    path.write_text("max_iter = 1\n" + MINIMAL)
    problem = load_problem(path)
    assert problem.max_iter == 1 and read_task(path).max_iter == 1
    assert lietraj.solve(problem, verify=False).iterations == 1
    assert lietraj.solve(problem, verify=False, max_iter=3).iterations > 1


def test_a_task_files_controller_reaches_its_result(tmp_path):
    """``controller`` in the file: the result records it, for ``auto`` to run it (tests/test_lqr.py); without it none."""
    import lietraj

    path = tmp_path / "stand.toml"
    path.write_text('controller = "track"\n' + MINIMAL)
    assert lietraj.solve(load_problem(path), verify=False, max_iter=1).options["controller"] == "track"
    path.write_text(MINIMAL)
    assert "controller" not in lietraj.solve(load_problem(path), verify=False, max_iter=1).options

