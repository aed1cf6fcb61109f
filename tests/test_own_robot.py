"""A robot of your own from a task file ([robot]), its own floating joint, results that rebuild it, full target poses."""

from __future__ import annotations

import json
import os
import re
import types

import numpy as np
import pinocchio as pin
import pytest

import lietraj
from lietraj.cli import main
from lietraj.robots import robot_from_spec, robot_from_urdf, robot_of, robots_directory, urdf_model
from lietraj.tasks import load_problem, read_task
from lietraj.verify import task_outcome
from lietraj.viz.compact import page_commands

SOLO = robots_directory() / "solo_description"
FEET = ("FL", "FR", "HL", "HR")


def solo_task(tmp_path, robot_lines: str = "", stance: str | None = None, urdf: str | None = None, extra: str = "",
              h: float = 0.05, durations: tuple[float, float, float] = (0.2, 0.2, 0.2), dx: float = 0.0) -> os.PathLike:
    """A Solo-12 hop in tmp_path (stance, flight, stance), its [robot] table with paths relative to the task file."""
    rel = lambda path: os.path.relpath(path, tmp_path)
    urdf = urdf or rel(SOLO / "robots/solo12.urdf")
    stance = stance or f'{{ srdf = "{rel(SOLO / "srdf/solo.srdf")}", state = "standing" }}'
    contacts = "\n".join(f'{leg} = [{{ frame = "{leg}_contact", parent = "{leg}_FOOT" }}]' for leg in FEET)
    text = f"""h = {h}
target_displacement = [{dx}, 0.0, 0.0]
{extra}
[robot]
urdf = "{urdf}"
package_dir = "{rel(robots_directory().parent.parent)}"
stance = {stance}
{robot_lines}
[robot.contacts]
{contacts}
[[phases]]
contacts = {list(FEET)}
duration = {durations[0]}
[[phases]]
contacts = []
duration = {durations[1]}
[[phases]]
contacts = {list(FEET)}
duration = {durations[2]}
""".replace("'", '"')
    path = tmp_path / "solo-hop.toml"
    path.write_text(text)
    return path


def floating_urdf(tmp_path) -> str:
    """Solo-12's URDF declaring its own floating joint "float" from a world link."""
    text = (SOLO / "robots/solo12.urdf").read_text().replace(
        '<link name="base_link">',
        '<link name="world"/><joint name="float" type="floating"><parent link="world"/><child link="base_link"/></joint>'
        '<link name="base_link">', 1)
    path = tmp_path / "solo12_floating.urdf"
    path.write_text(text)
    return path.name


def contact_heights(robot) -> np.ndarray:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.stance_q)
    return np.array([data.oMf[robot.frame_id(p)].translation[2] for p in robot.contact_points])


def test_srdf_stance_is_lowered_onto_the_ground(tmp_path):
    """Solo-12's SRDF "standing" holds the feet 19 mm up: the base comes down until they touch."""
    robot = load_problem(solo_task(tmp_path)).robot
    srdf_height = 0.235
    assert robot.name == "solo12" and robot.model.nq == 19
    assert 0.015 < srdf_height - robot.stance_q[2] < 0.025
    np.testing.assert_allclose(contact_heights(robot), 0.0, atol=1e-12)
    np.testing.assert_allclose(robot.stance_q[7:10], [0.1, 0.8, -1.6])


def test_own_floating_joint_is_used_not_doubled(tmp_path):
    name = floating_urdf(tmp_path)
    model = urdf_model(tmp_path / name)
    assert model.nq == 19 and model.names[1] == "float" and model.joints[1].shortname() == "JointModelFreeFlyer"
    stance = pin.neutral(model)
    stance[2], stance[7:] = 0.4, 0.0
    problem = load_problem(solo_task(tmp_path, urdf=name, stance=str(stance.tolist()), robot_lines="ground_groups = []"))
    assert problem.robot.model.nq == 19 and problem.robot.name == "solo12_floating"
    assert robot_from_urdf(tmp_path / name, ["FL_FOOT"]).model.nq == 19
    from lietraj.viz.player import visual_models

    visual_model, visual = visual_models(problem.robot)
    assert visual_model.nq == 19 and len(visual.geometryObjects) > 0


ANYMAL = "package://example-robot-data/robots/anymal_c_simple_description"


def anymal_task(tmp_path, extra: str = "") -> os.PathLike:
    """ANYmal C standing for 0.2 s, its [robot] table on example-robot-data's files. Its URDF names each
    link after the joint it hangs from (LF_KFE is both)."""
    contacts = "\n".join(f'{leg} = [{{ frame = "{leg}_contact", parent = "{leg}_FOOT" }}]' for leg in ("LF", "RF", "LH", "RH"))
    path = tmp_path / "anymal.toml"
    path.write_text(f"""h = 0.05
{extra}
[robot]
name = "anymal_c"
urdf = "{ANYMAL}/urdf/anymal.urdf"
stance = {{ srdf = "{ANYMAL}/srdf/anymal.srdf", state = "standing" }}
[robot.contacts]
{contacts}
[[phases]]
contacts = ["LF", "RF", "LH", "RH"]
duration = 0.2
""")
    return path


def test_a_urdf_that_names_a_link_and_a_joint_alike(tmp_path, capsys):
    """Each frame look-up takes the type it means: ``body_clearance = ["*_KFE"]`` keeps the knee joints'
    origins above the ground (the joint frames LF_KFE ...), and a contact point on "LF_KFE" hangs from the
    link. Pinocchio's look-up without a type raised "Several frames match the filter"."""
    path = anymal_task(tmp_path, extra='body_clearance = ["*_KFE"]')
    assert main(["check", str(path)]) == 0
    capsys.readouterr()
    problem = load_problem(path)
    robot, model = problem.robot, problem.robot.model
    assert {frame.type for frame in model.frames if frame.name == "LF_KFE"} == {pin.FrameType.BODY, pin.FrameType.JOINT}
    assert problem.clearance_points == ("LF_KFE_origin", "LH_KFE_origin", "RF_KFE_origin", "RH_KFE_origin")  # the model's order
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.stance_q)
    for name in problem.clearance_points:
        origin = model.frames[robot.frame_id(name)]
        joint = name.removesuffix("_origin")
        assert (model.frames[origin.parentFrame].name, model.frames[origin.parentFrame].type) == (joint, pin.FrameType.JOINT)
        np.testing.assert_allclose(data.oMf[robot.frame_id(name)].translation, data.oMi[model.getJointId(joint)].translation, atol=1e-12)
    urdf = robots_directory() / ANYMAL.removeprefix("package://example-robot-data/robots/") / "urdf/anymal.urdf"
    knee = robot_from_urdf(urdf, {"LF_shin": ["LF_KFE", [0.0, 0.0, -0.2]]})
    point = knee.model.frames[knee.frame_id("LF_shin")]
    link = knee.model.frames[point.parentFrame]
    assert (link.name, link.type) == ("LF_KFE", pin.FrameType.BODY)
    np.testing.assert_allclose(point.placement.translation, (link.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.2]))).translation)


def test_meshes_not_found_name_the_package_folder(tmp_path):
    from lietraj.viz.player import visual_models

    path = solo_task(tmp_path)
    path.write_text("\n".join(line for line in path.read_text().splitlines() if not line.startswith("package_dir")))
    robot = load_problem(path).robot
    assert robot.package_dir is None
    with pytest.raises(ValueError, match=r"could not be found.*package folder: None; a task file's \[robot\] sets it with package_dir"):
        visual_models(robot)


def test_locked_joints_and_joint_limits_apply_to_an_own_robot(tmp_path):
    """Locked joints are held at zero (the SRDF's 0.1 rad hip abductions of all four legs: the feet stay level)."""
    path = solo_task(tmp_path, robot_lines=f'locked_joints = {[f"{leg}_HAA" for leg in FEET]}'.replace("'", '"'),
                     extra='[joint_limits]\n"*_KFE" = { effort = 2.7, velocity = 30.0 }\n')
    robot = load_problem(path).robot
    assert robot.model.nq == 15 and not robot.model.existJointName("FL_HAA")
    knee = robot.model.joints[robot.model.getJointId("HR_KFE")].idx_v
    assert robot.model.effortLimit[knee] == 2.7 and robot.model.velocityLimit[knee] == 30.0
    assert robot.joint_limits == {"*_KFE": {"effort": 2.7, "velocity": 30.0}}
    assert load_problem(path, stock_limits=True).robot.model.effortLimit[knee] == 1000.0
    np.testing.assert_allclose(contact_heights(robot), 0.0, atol=1e-12)


def test_a_result_keeps_what_rebuilds_the_robot(tmp_path):
    """The robot spec in a result rebuilds the robot: own floating joint, locked joints, stance, points."""
    name = floating_urdf(tmp_path)
    full = urdf_model(tmp_path / name)
    stance = np.delete(pin.neutral(full), full.joints[full.getJointId("FL_HAA")].idx_q)
    stance[2] = 0.5
    path = solo_task(tmp_path, urdf=name, stance=str(stance.tolist()), robot_lines='ground_groups = []\nlocked_joints = ["FL_HAA"]',
                     extra='[joint_limits]\n"*_KFE" = { effort = 2.0 }\n')
    robot = load_problem(path).robot
    kept = json.loads(json.dumps(robot.spec))  # what a result file holds
    rebuilt = robot_of(types.SimpleNamespace(robot=robot.name, robot_spec=kept, joint_limits=robot.joint_limits))
    assert rebuilt.model.nq == robot.model.nq == 18 and rebuilt.model.names[1] == "float"
    assert rebuilt.contact_frames() == robot.contact_frames() and rebuilt.contact_groups == robot.contact_groups
    np.testing.assert_array_equal(rebuilt.stance_q, robot.stance_q)
    np.testing.assert_array_equal(rebuilt.model.effortLimit, robot.model.effortLimit)
    assert robot_from_spec(kept).package_dir == robot.package_dir


def rel_srdf(tmp_path) -> str:
    return os.path.relpath(SOLO / "srdf/solo.srdf", tmp_path)


BAD_ROBOTS = {
    "no URDF": (dict(urdf="nowhere/solo12.urdf"), r"robot\.urdf: no file .*nowhere/solo12\.urdf"),
    "not a URDF": (dict(urdf="broken.urdf"), r"robot\.urdf: The file .*broken\.urdf does not contain a valid URDF model"),
    "no such frame": (dict(replace=('parent = "FL_FOOT"', 'parent = "FL_TOE"')), r"robot\.contacts\.FL\[0\]\.parent: solo12\.urdf has no frame 'FL_TOE'"),
    "frame taken": (dict(replace=('frame = "FL_contact"', 'frame = "FL_FOOT"')), r"robot\.contacts\.FL\[0\]\.frame: solo12\.urdf has a frame 'FL_FOOT' already"),
    "stance off the ground": (dict(stance="lifted"), r"robot\.stance: contact point 'FL_contact' is 0\.0[0-9]+ m off the ground"),
    "bad SRDF state": (dict(stance="state"), r"robot\.stance\.state: solo\.srdf has no state 'sitting' \(states: standing, straight_standing\)"),
    "short stance": (dict(stance="[0.0, 0.0, 0.3]"), r"robot\.stance: has 3 numbers, the model needs 19"),
    "unknown key": (dict(robot_lines="colour = 1"), r"robot\.colour: unknown key"),
    "locked unknown": (dict(robot_lines='locked_joints = ["FL_HIP"]'), r"robot\.locked_joints: .*FL_HIP"),
    "study name": (dict(robot_lines='name = "go2"'), r"robot\.name: 'go2' is a built-in robot's name"),
    "bad ground group": (dict(robot_lines='ground_groups = ["FL", "tail"]'), r"robot\.ground_groups: \['tail'\] are not contact groups"),
}


@pytest.mark.parametrize("case", list(BAD_ROBOTS))
def test_bad_robot_table_is_one_line_naming_file_and_key(tmp_path, case, capsys):
    change, message = BAD_ROBOTS[case]
    stance = {"lifted": "[0, 0, 0.3, 0, 0, 0, 1" + ", 0.1, 0.8, -1.6" * 4 + "]",  # the feet 8 cm up
              "state": f'{{ srdf = "{rel_srdf(tmp_path)}", state = "sitting" }}'}.get(change.get("stance"), change.get("stance"))
    (tmp_path / "broken.urdf").write_text("<robot")
    path = solo_task(tmp_path, robot_lines=change.get("robot_lines", ""), stance=stance, urdf=change.get("urdf"))
    if "replace" in change:
        path.write_text(path.read_text().replace(*change["replace"]))
    assert main(["solve", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "solo-hop.toml: " in err[0], err
    assert re.search(message, err[0]), err[0]


def yaw_of(q: np.ndarray) -> float:
    return float(pin.rpy.matrixToRpy(pin.Quaternion(q[3:7]).toRotationMatrix())[2])


@pytest.mark.parametrize("key, value", [("target_yaw", "0.5"), ("target_rpy", "[0.0, 0.0, 0.5]"),
                                        ("target_quaternion", f"[0.0, 0.0, {np.sin(0.25)}, {np.cos(0.25)}]")])
def test_target_orientation_keys_turn_the_start(tmp_path, key, value):
    path = tmp_path / "turn.toml"
    path.write_text(f'robot = "go2"\nh = 0.05\ntarget_displacement = [0.1, 0.0, 0.0]\n{key} = {value}\n'
                    '[[phases]]\ncontacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]\nduration = 0.2\n')
    problem = load_problem(path)
    assert np.isclose(yaw_of(problem.target_q), 0.5) and np.isclose(yaw_of(problem.start_q), 0.0)
    np.testing.assert_allclose(problem.target_q[:3], problem.start_q[:3] + [0.1, 0.0, 0.0])
    np.testing.assert_array_equal(problem.target_q[7:], problem.start_q[7:])
    assert read_task(path).target.rotation is not None


@pytest.mark.parametrize("lines, message", [
    ("target_yaw = 0.5\ntarget_rpy = [0, 0, 0.5]", "give at most one of target_yaw, target_rpy"),
    ("target_quaternion = [0, 0, 0, 0]", "target_quaternion must not be zero"),
    ("target_quaternion = [0, 0, 1]", "target_quaternion must be a list of 4 numbers"),
    ("target_rpy = [0, 0]", "target_rpy must be a list of 3 numbers"),
])
def test_bad_target_orientation(tmp_path, lines, message):
    path = tmp_path / "turn.toml"
    path.write_text(f'robot = "go2"\nh = 0.05\ntarget_displacement = [0, 0, 0]\n{lines}\n[[phases]]\ncontacts = []\nduration = 0.2\n')
    with pytest.raises(ValueError, match=message) as error:
        load_problem(path)
    assert "turn.toml" in str(error.value)


def test_build_problem_rejects_a_non_rotation():
    robot = lietraj.load_robot("tiny")
    with pytest.raises(ValueError, match="3 x 3 rotation matrix"):
        lietraj.build_problem(robot, "se3", [lietraj.Phase(("left_foot",), 0.1)], h=0.05,
                              target=lietraj.Target(rotation=2 * np.eye(3)))


def test_task_done_holds_the_target_rotation():
    """Landing at the target position but not turned is not the task."""
    robot = lietraj.load_robot("tiny")
    problem = lietraj.build_problem(robot, "se3", [lietraj.Phase(("left_foot", "right_foot"), 0.2)], h=0.05,
                                    target=lietraj.Target(rotation=pin.rpy.rpyToMatrix(0.0, 0.0, 0.3)))
    turned = types.SimpleNamespace(converged=True, q=np.stack([problem.start_q, problem.target_q]))
    assert task_outcome(turned, problem)[0]
    unturned = types.SimpleNamespace(converged=True, q=np.stack([problem.start_q, problem.start_q]))
    assert not task_outcome(unturned, problem)[0]


def test_solve_fills_task_done_for_any_problem(go2_hop):
    """go2_hop is lietraj.solve on a problem built in Python, not a task run."""
    assert go2_hop.task_done is True and go2_hop.flip_angle_rad is None and go2_hop.inverted_fraction is None


def test_the_solo12_example_through_the_whole_command_line(tmp_path, capsys):
    """problems/solo12-turn.toml: solve (se3), then show, plot, export and verify from the files alone."""
    out = tmp_path / "run"
    assert main(["solve", "solo12-turn", "--out", str(out), "--quiet", "--no-viz"]) == 0
    result = lietraj.load_result(out / "result.npz")
    assert result.robot == "solo12" and result.task_done and np.isclose(yaw_of(result.q[-1]), np.pi / 2, atol=1e-3)
    assert main(["show", str(out / "result.npz"), "--html", str(tmp_path / "motion.html")]) == 0
    commands = page_commands((tmp_path / "motion.html").read_text(encoding="utf-8"))  # the meshes, found through the
    assert sum(b"/meshcat/robot/visuals/" in c and b"set_object" in c for c in commands) == 17  # result's package folder
    assert main(["plot", str(out / "result.npz"), "--png", str(tmp_path / "plots.png")]) == 0
    assert main(["export", str(out / "result.npz"), "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "t.json")]) == 0
    for path in (out / "result.npz", tmp_path / "t.csv", tmp_path / "t.json"):
        assert main(["verify", str(path)]) == 0, path
    assert "verify -> passed" in capsys.readouterr().out


def test_the_issue_12_hop_with_stock_limits_is_rejected_beyond_the_grid(tmp_path, capsys):
    """Issue 12's Solo-12 hop (example-robot-data's limits: 1000 rad/s, 1000 N m): Ipopt converges to a
    0.3 s flight that rises metres, every equation of the transcription met; `lietraj verify` rejects it
    and names checks that do not rest on those equations."""
    task = solo_task(tmp_path, h=0.02, durations=(0.5, 0.3, 0.5), dx=0.2)
    out = tmp_path / "run"
    assert main(["solve", str(task), "--out", str(out), "--quiet", "--no-viz"]) == 4
    result = lietraj.load_result(out / "result.npz")
    assert result.converged and result.task_done
    assert result.q[:, 2].max() - result.q[0, 2] > 1.0  # a free fall of 0.3 s rises 11 cm
    capsys.readouterr()
    assert main(["verify", str(out / "result.npz"), "--json"]) == 4
    report = json.loads(capsys.readouterr().out)
    assert {"ballistic_flight", "com_acceleration", "angular_momentum", "rollout_base_position"} <= set(report["failed"])
    assert not {"base_wrench", "torque_mismatch", "friction_excess", "contact_height", "slip"} & set(report["failed"])
