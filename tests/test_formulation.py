"""The formulation options: joint-limit overrides (API and task files), the study tasks' reference limits,
the quaternion warm start's sign, the options a run records, and the ablation report."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lietraj import load_robot
from lietraj.robots import JointLimits, with_joint_limits
from lietraj.study import report
from lietraj.study.ablation import variant_of
from lietraj.study.store import Store
from lietraj.tasks import load_problem, read_task
from lietraj.transcription import Transcription
from lietraj.warmstart import initial_guess

TASK = """robot = "go2"
h = 0.05
target_displacement = [0.0, 0.0, 0.0]
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 0.1
"""


def _effort(robot, joint):
    model = robot.model
    return model.effortLimit[model.joints[model.getJointId(joint)].idx_v]


def test_overrides_by_name_and_pattern_leave_the_original_alone():
    g1 = load_robot("g1")
    changed = with_joint_limits(g1, {"*_ankle_*": JointLimits(effort=50.0, velocity=37.0), "waist_pitch_joint": {"lower": -0.1, "upper": 0.2}})
    assert _effort(changed, "left_ankle_roll_joint") == 50.0 and _effort(g1, "left_ankle_roll_joint") == 35.0
    joint = changed.model.joints[changed.model.getJointId("waist_pitch_joint")]
    assert changed.model.lowerPositionLimit[joint.idx_q] == -0.1 and changed.model.upperPositionLimit[joint.idx_q] == 0.2
    assert changed.model.velocityLimit[changed.model.joints[changed.model.getJointId("right_ankle_pitch_joint")].idx_v] == 37.0
    assert changed.joint_limits == {"*_ankle_*": {"effort": 50.0, "velocity": 37.0}, "waist_pitch_joint": {"lower": -0.1, "upper": 0.2}}
    assert _effort(load_robot("g1", changed.joint_limits), "right_ankle_pitch_joint") == 50.0  # what a result file rebuilds


@pytest.mark.parametrize("overrides, message", [
    ({"elbow_of_mars": {"effort": 1.0}}, "no joint of robot 'go2' matches 'elbow_of_mars'"),
    ({"FL_*": {"effort": -1.0}}, "effort must be a positive number"),
    ({"FL_calf_joint": {"lower": 1.0, "upper": 0.0}}, "lower 1.0 is above upper 0.0"),
    ({"FL_calf_joint": {"lower": 10.0}}, "lower above upper"),
    ({"root*": {"velocity": 3.0}}, "'root\\*' matches only the floating base 'root_joint' of robot 'go2', which has no limits"),
])
def test_bad_overrides_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        load_robot("go2", overrides)


def test_every_joint_pattern_leaves_the_floating_base_alone():
    """``"*"`` matches the root joint's name too, but the root (the floating base) has no limits: it takes
    every joint after it, and the base keeps Pinocchio's unbounded free-flyer limits."""
    go2 = load_robot("go2")
    changed = with_joint_limits(go2, {"*": JointLimits(effort=10.0, velocity=3.0, lower=-0.5, upper=0.5)})
    model, stock = changed.model, go2.model
    assert np.all(model.effortLimit[6:] == 10.0) and np.all(model.velocityLimit[6:] == 3.0)
    assert np.all(model.lowerPositionLimit[7:] == -0.5) and np.all(model.upperPositionLimit[7:] == 0.5)
    for limits in ("effortLimit", "velocityLimit"):
        assert np.array_equal(getattr(model, limits)[:6], getattr(stock, limits)[:6])
    for limits in ("lowerPositionLimit", "upperPositionLimit"):
        assert np.array_equal(getattr(model, limits)[:7], getattr(stock, limits)[:7])


def test_task_file_limits(tmp_path):
    path = tmp_path / "stand.toml"
    path.write_text(TASK + '[joint_limits]\n"*_calf_joint" = { effort = 60.0 }\n')
    assert _effort(load_problem(path).robot, "RR_calf_joint") == 60.0
    assert _effort(load_problem(path, stock_limits=True).robot, "RR_calf_joint") == _effort(load_robot("go2"), "RR_calf_joint")
    for text, message in [('"FL_calf_joint" = { torque = 1.0 }', r"joint_limits.FL_calf_joint: unknown key 'torque'"),
                          ('"FL_calf_joint" = 3', "joint_limits.FL_calf_joint must be a table"),
                          ('"FL_calf_joint" = { effort = "lots" }', "effort must be a number"),
                          ('"nope" = { effort = 1.0 }', "no joint of robot 'go2' matches 'nope'")]:
        path.write_text(TASK + "[joint_limits]\n" + text + "\n")
        with pytest.raises(ValueError, match=str(path).replace(".", r"\.")) as error:
            load_problem(path)
        assert message.replace("\\", "") in str(error.value)


def test_study_tasks_carry_the_reference_models_limits():
    backflip = load_problem("backflip").robot
    assert _effort(backflip, "waist_pitch_joint") == 50.0 and _effort(backflip, "left_ankle_pitch_joint") == 50.0
    assert _effort(backflip, "waist_yaw_joint") == 88.0  # unchanged
    for task in ("walk", "hopscotch", "big-jump", "handstand"):
        talos = load_problem(task).robot
        assert _effort(talos, "leg_left_4_joint") == 400.0 and _effort(talos, "leg_right_4_joint") == 400.0
        assert _effort(load_problem(task, stock_limits=True).robot, "leg_left_4_joint") == 300.0
    assert read_task("sideflip").joint_limits is None


@pytest.mark.parametrize("name", ["quat1", "quat2", "quat3"])
def test_quaternion_warm_start_sign(name):
    """Along the back-flip's hint the continuous sign reaches -rho at the last hinted node; the hemisphere keeps w >= 0."""
    problem = load_problem("backflip", name)
    hint = problem.orientation_hint
    for sign, expect_negative in (("hemisphere", False), ("continuous", True)):
        layout = Transcription(problem).layout
        x = initial_guess(layout, quaternion_sign=sign)[layout.base_idx]
        w = x[:, 6]
        assert (np.min(w[hint.first : hint.last + 1]) < -0.9) == expect_negative, sign
        poses = [pin.XYZQUATToSE3(np.r_[row[:3], row[3:] / np.linalg.norm(row[3:])]) for row in x]  # the same rotations either way
        assert np.allclose(poses[hint.last].rotation, pin.XYZQUATToSE3(problem.start_q[:7]).rotation, atol=1e-9)
    with pytest.raises(ValueError, match="quaternion_sign must be one of"):
        initial_guess(Transcription(problem).layout, quaternion_sign="north")


def test_warm_start_contacts(tmp_path):
    """"frame" (the reference code's): each force m g / n along its contact frame's z at the node's
    warm-start pose, every contact position at 0; "stance" (the study's, docs/study-settings.md): along the world's z, at the points."""
    frame = load_problem("handstand", "se3")
    assert frame.formulation.warm_start_contacts == "frame" and frame.orientation_hint is not None
    stance = frame.with_formulation(warm_start_contacts="stance")
    model, data = frame.robot.model, frame.robot.model.createData()
    for problem in (frame, stance):
        layout = Transcription(problem).layout
        z = initial_guess(layout)
        bases = problem.representation.configs(z[layout.base_idx])
        for k in (0, frame.orientation_hint.first + 5):
            pin.framesForwardKinematics(model, data, np.r_[bases[k], z[layout.joint_idx[k]]])
            share = problem.weight / len(layout.force_idx[k])
            for j, index in layout.force_idx[k].items():
                if problem is frame:
                    assert np.allclose(z[index], share * data.oMf[layout.frame_ids[j]].rotation[:, 2])
                    assert np.all(z[layout.pos_idx[k][j]] == 0.0)
                else:
                    assert np.allclose(z[index], [0.0, 0.0, share])
    path = tmp_path / "stand.toml"
    path.write_text('warm_start_contacts = "zero"\n' + TASK)
    with pytest.raises(ValueError, match="warm_start_contacts must be one of stance, frame"):
        load_problem(path)


def test_warm_start_contacts_is_an_override_of_load_problem_run_task_and_the_cli(tmp_path, monkeypatch):
    """``warm_start_contacts`` replaces the task file's (handstand.toml's "frame") in load_problem, in run_task's warm
    start, in result.options, and from ``lietraj solve --warm-start-contacts``; a bad value is one clear error."""
    import lietraj.run
    from lietraj.cli import main
    from lietraj.run import run_task

    assert load_problem("handstand", warm_start_contacts="stance").formulation.warm_start_contacts == "stance"
    with pytest.raises(ValueError, match="warm_start_contacts must be one of stance, frame"):
        load_problem("handstand", warm_start_contacts="zero")
    stance = load_problem("handstand", warm_start_contacts="stance")
    started_from, options = [], []
    solve_for_real = lietraj.run.solve
    monkeypatch.setattr(lietraj.run, "solve", lambda problem, guess, **kwargs: started_from.append(guess) or solve_for_real(problem, guess, **kwargs))
    monkeypatch.setattr(lietraj.run, "judge", lambda result, problem: options.append(result.options) or result)
    run_task("handstand", warm_start_contacts="stance", max_iter=1)
    assert np.array_equal(started_from[-1], initial_guess(Transcription(stance).layout))
    assert options[-1]["warm_start_contacts"] == "stance"
    main(["solve", "handstand", "--warm-start-contacts", "stance", "--max-iter", "1", "--no-viz", "--quiet", "--out", str(tmp_path)])
    assert options[-1]["warm_start_contacts"] == "stance"


def _run(task, rep, form, stock, iterations, converged=True, dynamics=None, verified=False):
    extra = {} if dynamics is None else {"dynamics": dynamics}  # rows from before the option do not say
    return dict(task=task, representation=rep, sigma=0.0, seed=0, options_hash=f"{form}{stock}{dynamics}", run_status="ok",
                converged=converged, task_done=converged, iterations=iterations, force_bound=form, stock_limits=stock,
                grad_evals=1, jac_evals=1, obj_evals=1, wall_time_s=1.0, verify={"passed": verified}, **extra)


def test_ablation_report_and_the_study_tables_keep_to_the_study_formulation(tmp_path):
    with Store(tmp_path / "study.sqlite") as store:
        for form, stock, its in [("norm", False, 11), ("squared", False, 23), ("norm", True, 10), ("squared", True, 25)]:
            store.put(_run("big-jump", "se3", form, stock, its))
        store.put(_run("big-jump", "se3", "norm", False, 12, dynamics="average", verified=True))
        store.put(_run("big-jump", "quat2", "norm", False, 14))
        store.put(_run("big-jump", "quat2", "squared", True, 200, converged=False))
    written = {p.name for p in report.render(tmp_path)}
    assert written == {"table3.md", "table3.csv", "ablation.md"}
    table3 = (tmp_path / "table3.md").read_text()
    assert "| big-jump | se3 | – | 11 |" in table3 and "| big-jump | quat2 | – | 14 |" in table3  # the study's formulation only
    text = (tmp_path / "ablation.md").read_text()
    assert "| big-jump | se3 | 11 ✓ | 23 ✓ | 10 ✓ | 25 ✓ | 12 ✓ v |" in text
    assert "| big-jump | quat2 | 14 ✓ | – | – | 200 ✗ | – |" in text
    assert "| big-jump | 10–25 (x2.5) | 14 | 11–14 (x1.3) |" in text
    assert variant_of({}) == ("norm", False, "node")  # rows that do not say are the study's


def test_on_ground_take_off_keeps_each_foot_on_the_ground_at_its_first_node_off_it():
    """Under take_off = "on_ground" the Go2 hop's feet are within TAKE_OFF_RISE of the ground at the first flight
    node (bounded rows there, unbounded elsewhere); under "free", the paper's, they are centimetres up."""
    import lietraj
    from lietraj.formulation import TAKE_OFF_RISE

    from conftest import go2_hop_problem

    free = go2_hop_problem()
    first = int(np.flatnonzero(~free.in_contact().any(axis=1))[0])
    heights = {}
    for form in ("free", "on_ground"):
        problem = free.with_formulation(take_off=form)
        t = Transcription(problem)
        upper = {(label.node, label.point): t.constraint_upper[label.start] for label in t.rows_of("clearance")}
        feet = problem.robot.contact_points
        expected = TAKE_OFF_RISE if form == "on_ground" else np.inf
        assert [upper[(first, p)] for p in feet] == [expected] * 4
        assert all(np.isinf(upper[(first + 1, p)]) for p in feet)
        result = lietraj.solve(problem)
        assert result.converged and result.verify["passed"], result.verify["failed"]
        model, data = problem.robot.model, problem.robot.model.createData()
        pin.framesForwardKinematics(model, data, result.q[first])
        heights[form] = max(data.oMf[problem.robot.frame_id(p)].translation[2] for p in feet)
    assert heights["on_ground"] <= TAKE_OFF_RISE + 1e-6 < 0.005 < heights["free"], heights


@pytest.mark.parametrize("terrain", ["flat", "terrain"])
def test_the_inscribed_friction_pyramid_holds_only_forces_within_the_coulomb_cone(terrain):
    """Under friction_cone = "inscribed" a contact force along a diagonal of the surface at the cone's edge,
    |f_t| = mu f_n, just holds, and one along a tangent axis at mu f_n does not; under the paper's pyramid both
    hold, and so does one along a diagonal at 1.4 mu f_n, outside the cone. With friction_share = 0.75 as well, the
    diagonal at mu f_n misses by a quarter."""
    from dataclasses import replace

    from cases import small_problem
    from lietraj.terrain import surface_frame

    problem = small_problem("tiny", "se3", terrain)
    label = "friction" if terrain == "flat" else "surface_friction"
    slack = {}
    for form in ("pyramid", "inscribed", "inscribed, share 0.75"):
        share = 0.75 if "share" in form else 1.0
        t = Transcription(replace(problem.with_formulation(friction_cone=form.split(",")[0]), friction_share=share))
        z, g = initial_guess(t.layout), np.zeros(t.n_constraints)
        row = t.rows_of(label)[0]
        pair = t.layout.pair_of[(row.node, t.layout.points.index(row.point))]
        xy = z[t.layout.pos_cols[pair, :2]][None]
        mu = float(t.problem.terrain.friction_at(xy)[0][0])
        normal, t1, t2 = surface_frame(t.problem.terrain.height(xy)[1])[0][0]
        for name, tangent in (("diagonal at mu", mu * (t1 + t2) / np.sqrt(2)), ("axis at mu", mu * t1),
                              ("diagonal at 1.4 mu", 1.4 * mu * (t1 + t2) / np.sqrt(2))):
            z[t.layout.force_cols[pair]] = 100.0 * (normal + tangent)
            t.constraints(z, g)
            slack[form, name] = g[row.start:row.stop].min() / 100.0  # >= 0: within the rows
    assert min(slack["pyramid", name] for name in ("diagonal at mu", "axis at mu", "diagonal at 1.4 mu")) > -1e-9
    assert abs(slack["inscribed", "diagonal at mu"]) < 1e-9
    np.testing.assert_allclose(slack["inscribed", "axis at mu"], -(1 - 0.5**0.5) * mu, rtol=1e-9)
    np.testing.assert_allclose(slack["inscribed", "diagonal at 1.4 mu"], -0.4 * 0.5**0.5 * mu, rtol=1e-9)
    np.testing.assert_allclose(slack["inscribed, share 0.75", "diagonal at mu"], -0.25 * 0.5**0.5 * mu, rtol=1e-9)
