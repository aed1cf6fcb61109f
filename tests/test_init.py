"""Your own robot in ten minutes: ``lietraj robots``, ``lietraj init``, and the Python API's defaults that agree with
the task file's (``ground_groups``) and name their keywords (``representation=``, not ``repr=``)."""

from __future__ import annotations

import json
import shutil
import tomllib

import numpy as np
import pinocchio as pin
import pytest

import lietraj
from lietraj.cli import main
from lietraj.robot_init import HOP_TORQUE_RATE, find_feet, init_task, installed_robot, installed_robots, looks_like_a_foot
from lietraj.robots import ContactPoint, custom_robot, robots_directory, urdf_model
from lietraj.tasks import load_problem, read_task
from tests.conftest import go2_hop_problem

SOLO12 = robots_directory() / "solo_description/robots/solo12.urdf"


def test_robots_lists_the_legged_urdfs_by_the_names_init_takes():
    robots = {r.name: r for r in installed_robots()}
    assert robots["solo12"].joints == 12 and robots["solo12"].feet == ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")
    assert robots["anymal_c_simple"].urdf_text == "package://example-robot-data/robots/anymal_c_simple_description/urdf/anymal.urdf"
    assert robots["talos_reduced"].feet == ("left_sole_link", "right_sole_link")
    assert "panda" not in robots and installed_robot("panda").feet  # an arm: listed by --all only
    assert not any(r.own_floating_joint for r in robots.values())


def test_robots_command_prints_the_table(capsys):
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "joints", "root", "feet", "urdf"]
    solo = next(line.split() for line in lines if line.startswith("solo12 "))
    assert solo[1] == "12" and solo[-2] == "4" and solo[-1].endswith("solo_description/robots/solo12.urdf")
    assert main(["robots", "--all", "--json"]) == 0
    listed = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert listed["solo12"]["feet"] == ["FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT"] and "panda" in listed


def test_feet_are_the_lowest_foot_named_leaf_links():
    model = urdf_model(SOLO12)
    q = pin.neutral(model)
    q[model.idx_qs[model.getJointId("FL_KFE")]] = -1.0  # bends one knee: that foot leaves the ground
    feet = find_feet(model, q)
    assert feet.feet == ("FR_FOOT", "HL_FOOT", "HR_FOOT") and feet.named
    assert [name for name, _ in feet.candidates][-1] == "FL_FOOT"


@pytest.mark.parametrize("robot", ["solo12", "anymal_c_simple"])
def test_init_writes_a_task_that_check_accepts(robot, tmp_path, capsys):
    out = tmp_path / "hop.toml"
    assert main(["init", "--robot", robot, "--out", str(out)]) == 0
    spec = read_task(out)
    assert spec.robot.srdf is not None and spec.robot.state == "standing"  # both ship an SRDF
    assert len(spec.robot.contacts) == 4 and spec.robot.ground_groups == tuple(spec.robot.contacts)
    assert [p.duration for p in spec.phases] == [0.3, 0.15, 0.3] and spec.phases[1].contacts == ()
    assert spec.torque_rate == HOP_TORQUE_RATE and spec.force_rate > 0  # a new task's plan is smooth by default
    assert main(["check", str(out)]) == 0
    assert "exit 0" in capsys.readouterr().out


def test_init_of_a_urdf_without_an_srdf_writes_its_zero_pose_on_the_ground(tmp_path):
    urdf = tmp_path / "robot.urdf"
    shutil.copy(SOLO12, urdf)  # no srdf/ folder beside it
    out = tmp_path / "tasks" / "hop.toml"
    out.parent.mkdir()
    text = init_task(urdf, out, "mysolo")
    out.write_text(text)
    stance = tomllib.loads(text)["robot"]["stance"]
    assert tomllib.loads(text)["robot"]["urdf"] == "../robot.urdf"
    robot = load_problem(out).robot
    assert len(stance) == robot.model.nq and np.allclose(stance[7:], 0.0)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.array(stance))
    heights = [data.oMf[robot.model.getFrameId(f"{leg}_FOOT")].translation[2] for leg in ("FL", "FR", "HL", "HR")]
    assert np.allclose(heights, 0.0, atol=1e-6)
    assert "placeholders (up to 1000 N m" in text  # Solo-12's URDF limits


def test_init_refuses_bad_input_in_one_line(tmp_path, capsys):
    out = tmp_path / "hop.toml"
    out.write_text("")
    assert main(["init", "--robot", "solo12", "--out", str(out)]) == 2
    assert "exists; give --force" in capsys.readouterr().err
    assert main(["init", "--robot", "solo13", "--out", str(tmp_path / "a.toml")]) == 2
    assert "no installed robot 'solo13'" in capsys.readouterr().err
    assert main(["init", "--robot", "solo12", "--feet", "FL_FOOT,paw", "--out", str(tmp_path / "b.toml")]) == 2
    assert "has no links ['paw']" in capsys.readouterr().err
    assert main(["init", "--robot", "solo12", "--feet", "FL_FOOT,FR_LOWER_LEG", "--out", str(tmp_path / "c.toml")]) == 2
    assert "do not stand level" in capsys.readouterr().err
    assert main(["init", "--robot", "go2", "--out", str(tmp_path / "d.toml")]) == 0  # a built-in robot's name
    assert tomllib.loads((tmp_path / "d.toml").read_text())["robot"]["name"] == "my-go2"
    assert not (tmp_path / "a.toml").exists() and not (tmp_path / "b.toml").exists()


@pytest.mark.parametrize("robot", ["solo12", "anymal_c_simple"])
def test_inits_hop_solves_to_a_verified_plan(robot, tmp_path):
    """The first hop as written, solved as `lietraj solve FILE` does (about a second each here: 18 and 15 iterations)."""
    out = tmp_path / f"{robot}-hop.toml"
    assert main(["init", "--robot", robot, "--out", str(out)]) == 0
    result = lietraj.solve(load_problem(out))
    assert result.converged and result.task_done and result.verify["passed"], (result.message, result.verify["failed"])


def test_ground_groups_default_to_every_group_as_in_a_task_file(tmp_path):
    go2 = lietraj.load_robot("go2")
    feet = {f"{leg}_foot": [ContactPoint(f"{leg}_sole", f"{leg}_foot", (0.0, 0.0, 5e-4))] for leg in ("FL", "FR")}
    robot = custom_robot("dog", go2.urdf_path, go2.stance_q, feet)  # the points 0.5 mm above the ground
    assert robot.spec["ground_groups"] == ["FL_foot", "FR_foot"]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.stance_q)
    assert abs(data.oMf[robot.frame_id("FL_sole")].translation[2]) < 1e-12  # snapped onto the ground
    assert custom_robot("dog", go2.urdf_path, go2.stance_q, feet, ground_groups=()).spec["ground_groups"] == []
    task = tmp_path / "dog.toml"
    contacts = "\n".join(f'{g} = [{{ frame = "{g[:2]}_sole", parent = "{g}", offset = [0.0, 0.0, 5e-4] }}]' for g in feet)
    task.write_text(f'h = 0.05\n[robot]\nname = "dog"\nurdf = "{go2.urdf_path}"\nstance = {go2.stance_q.tolist()}\n'
                    f'[robot.contacts]\n{contacts}\n[[phases]]\ncontacts = ["FL_foot"]\nduration = 0.1\n')
    assert load_problem(task).robot.spec["ground_groups"] == robot.spec["ground_groups"]


def test_repr_keyword_names_representation():
    with pytest.raises(TypeError, match=r"build_problem\(\) takes representation=, not repr="):
        lietraj.build_problem(lietraj.load_robot("go2"), repr="se3", phases=[], h=0.02)
    with pytest.raises(TypeError, match=r"load_problem\(\) takes representation=, not repr="):
        lietraj.load_problem("walk", repr="rpy")
    with pytest.raises(TypeError, match=r"run_task\(\) takes representation=, not repr="):
        lietraj.run_task("walk", repr="rpy")
    with pytest.raises(TypeError, match=r"solve\(\) takes the problem's representation"):
        lietraj.solve(go2_hop_problem(), repr="rpy")
    assert "representation" in __import__("inspect").signature(lietraj.build_problem).parameters


def test_init_moves_a_zero_pose_into_the_joint_limits(tmp_path):
    """Laikago's calves cannot be straight (its URDF has no SRDF): the stance holds them at their nearest limit."""
    out = tmp_path / "laikago-hop.toml"
    assert main(["init", "--robot", "laikago", "--out", str(out)]) == 0
    problem = load_problem(out)
    model, stance = problem.robot.model, problem.robot.stance_q
    calf = model.idx_qs[model.getJointId("FL_calf_joint")]
    assert stance[calf] == pytest.approx(model.upperPositionLimit[calf]) and stance[calf] < 0.0
    assert np.all(stance[7:] >= model.lowerPositionLimit[7:]) and np.all(stance[7:] <= model.upperPositionLimit[7:])


@pytest.mark.parametrize("name, foot", [("FL_FOOT", True), ("lf_foot", True), ("LFoot/FSR/HeelLeft_sensor", True),
                                        ("left_sole_link", True), ("left_ankle_roll_link", True), ("BL_contact", True),
                                        ("TorsoLeftIMULink", False), ("FL_calf_rotor", False), ("footprint_x", False)])
def test_a_foot_is_a_word_of_the_links_name(name, foot):
    assert looks_like_a_foot(name) is foot


def test_init_finds_the_folder_of_the_meshes_packages(tmp_path):
    """package://mybot/... meshes under a folder mybot above the URDF, or example-robot-data's installed ones."""
    urdf = tmp_path / "share" / "mybot" / "urdf" / "mybot.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(SOLO12.read_text().replace("package://example-robot-data/robots/solo_description", "package://mybot"))
    out = tmp_path / "tasks" / "hop.toml"
    out.parent.mkdir()
    robot = tomllib.loads(init_task(urdf, out))["robot"]
    assert robot["package_dir"] == "../share" and robot["urdf"] == "../share/mybot/urdf/mybot.urdf"
    shutil.copy(SOLO12, urdf)  # its meshes: package://example-robot-data/...
    assert tomllib.loads(init_task(urdf, out))["robot"]["package_dir"] == "package://"
    urdf.write_text(SOLO12.read_text().replace("package://example-robot-data/", "package://elsewhere/"))
    assert "package_dir" not in tomllib.loads(init_task(urdf, out))["robot"]
