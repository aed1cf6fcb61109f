"""Task files, warm starts and noise, task success on synthetic motions, the verifier, one real task."""

from __future__ import annotations

import tomllib

import numpy as np
import pinocchio as pin
import pytest

from lietraj.formulation import Costs
from lietraj.links import CLEARANCE_MARGIN, LINK_RADIUS
from lietraj.representations import REPRESENTATIONS
from lietraj.run import run_task, summary
from lietraj.task_check import angle_warnings
from lietraj.tasks import STUDY_TASKS, available_tasks, load_problem, read_task
from lietraj.transcription import Transcription
from lietraj.verify import TOLERANCES, accumulated_rotation, task_outcome
from lietraj.warmstart import initial_guess

EXPECTED_NODES = {"walk": 91, "hopscotch": 87, "big-jump": 47, "handstand": 69, "backflip": 49, "sideflip": 121}


def test_study_tasks_ship_and_parse():
    assert set(STUDY_TASKS) <= set(available_tasks())
    for task in STUDY_TASKS:
        spec = read_task(task)
        assert spec.n_nodes == EXPECTED_NODES[task], task
    flip = read_task("backflip")
    assert flip.robot == "g1" and flip.force_rate == 20.0 and flip.success.flip_axis == (0.0, 1.0, 0.0)
    assert flip.costs == Costs(w_q=1e-9, w_a=1e-6) and flip.h == 0.05


def test_every_shipped_task_file_builds_its_problem():
    """Each file in problems/ (the study's six and the examples) parses and builds, robot and rows included,
    and has no angle that `lietraj check` takes for degrees."""
    for task in available_tasks():
        problem = load_problem(task)
        spec = read_task(task)
        assert problem.n_nodes == spec.n_nodes, task
        assert angle_warnings(tomllib.loads(spec.path.read_text()), problem.robot.model) == [], task
    fine = load_problem("g1-backflip-fine")
    assert fine.upside_down_nodes == (96,) and len(fine.clearance_points) == 8 and fine.force_rate == 5.0


def test_phase_nodes_round_to_nearest():
    """0.3 / 0.05 is 5.999...: a truncation would give 5 intervals, rounding gives 6."""
    problem = load_problem("big-jump")
    assert problem.n_nodes == 20 + 6 + 20 + 1
    flight = [k for k, active in enumerate(problem.schedule) if not active]
    assert flight == list(range(20, 26))


BAD_FILES = {
    "unknown key": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\ncolour = 1\n[[phases]]\ncontacts = []\nduration = 0.1\n', "unknown key 'colour'"),
    "missing field": ('robot = "go2"\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = []\nduration = 0.1\n', "missing key 'h'"),
    "bad duration": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = []\nduration = 0\n', "phases\\[0\\].duration must be positive"),
    "unknown group": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = ["hoof"]\nduration = 0.1\n', "unknown contact group.*'hoof'"),
    "group twice": ('robot = "go2"\nh = 0.02\n[[phases]]\ncontacts = ["FL_foot", "FL_foot", "RL_foot", "RR_foot"]\nduration = 0.1\n', "phase 0 lists contact group\\(s\\) or point\\(s\\) \\['FL_foot'\\] more than once"),
    "unknown robot": ('robot = "atlas"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = []\nduration = 0.1\n', "robot: unknown robot 'atlas'"),
    "phase key": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = []\nduration = 0.1\nspeed = 2\n', "phases\\[0\\]: unknown key 'speed'"),
    "not toml": ("robot = \n", "not valid TOML"),
    "bad clearance": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\nbody_clearance = "yes"\n[[phases]]\ncontacts = []\nduration = 0.1\n', "body_clearance must be true, false or a list of joint-name patterns"),
    "clearance pattern": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\nbody_clearance = ["*_wrist_*"]\n[[phases]]\ncontacts = []\nduration = 0.1\n', "body_clearance: no joint of robot 'go2' matches '\\*_wrist_\\*'; joints: root_joint, FL_hip_joint"),
    "bad inverted phase": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = []\nduration = 0.1\n[success]\ninverted_phase = 3\n', "success.inverted_phase must be a phase index"),
    "bad clearance margin": ('robot = "go2"\nh = 0.02\nclearance_margin = -0.01\n[[phases]]\ncontacts = []\nduration = 0.1\n', "clearance_margin must be a distance >= 0"),
    "bad torque rate": ('robot = "go2"\nh = 0.02\ntorque_rate = 0\n[[phases]]\ncontacts = []\nduration = 0.1\n', "torque_rate must be positive, got 0"),
    "bad upside-down phase": ('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\nupside_down_phase = true\n[[phases]]\ncontacts = []\nduration = 0.1\n', "upside_down_phase must be a phase index"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_task_file_names_file_and_key(tmp_path, case):
    text, message = BAD_FILES[case]
    path = tmp_path / "mine.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as error:
        load_problem(path)
    assert "mine.toml" in str(error.value)


def test_body_clearance_for_chosen_joints(tmp_path):
    """A list of joint-name patterns keeps only those joints' origins above the ground."""
    path = tmp_path / "calves.toml"
    path.write_text('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\nbody_clearance = ["*_calf_joint", "FL_thigh_joint"]\n'
                    '[[phases]]\ncontacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]\nduration = 0.1\n')
    assert load_problem(path).clearance_points == ("FL_thigh_joint_origin", "FL_calf_joint_origin", "FR_calf_joint_origin",
                                                   "RL_calf_joint_origin", "RR_calf_joint_origin")


def test_clearance_margin_raises_the_link_ends(tmp_path):
    """``clearance_margin`` sets how far above its capsule's radius each link's end stays (the Go2's joint origins
    all end a link)."""
    text = ('robot = "go2"\nh = 0.02\nbody_clearance = true\n{}'
            '[[phases]]\ncontacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]\nduration = 0.1\n')
    heights = []
    for margin in ("", "clearance_margin = 0.05\n"):
        path = tmp_path / "margin.toml"
        path.write_text(text.format(margin))
        heights.append(load_problem(path).clearance_heights)
    assert len(heights[0]) == 13
    np.testing.assert_allclose(heights[0], LINK_RADIUS + CLEARANCE_MARGIN)
    np.testing.assert_allclose(heights[1], LINK_RADIUS + 0.05)


def test_own_task_file_and_unknown_task(tmp_path):
    path = tmp_path / "stand.toml"
    path.write_text('robot = "go2"\nh = 0.02\ntarget_displacement = [0, 0, 0]\n[[phases]]\ncontacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]\nduration = 0.1\n')
    problem = load_problem(path, representation="rpy")
    assert problem.n_nodes == 6 and problem.representation.name == "rpy"
    with pytest.raises(ValueError, match="unknown task 'moonwalk'"):
        load_problem("moonwalk")


@pytest.mark.parametrize("representation", list(REPRESENTATIONS))
def test_warm_start_shape_weight_and_hint(representation):
    problem = load_problem("backflip", representation)
    t = Transcription(problem).layout
    z = initial_guess(t)
    assert z.shape == (t.n_variables,) and np.all(np.isfinite(z))
    k = 5
    forces = np.array([z[i] for i in t.force_idx[k].values()])
    assert np.allclose(forces[:, 2].sum(), problem.weight) and np.allclose(forces[:, :2], 0)
    hint = problem.orientation_hint
    middle = (hint.first + hint.last) // 2
    expected = pin.exp3(np.array(hint.axis) * hint.angle_at(middle))
    assert np.allclose(t.rep.pose(z[t.base_idx[middle]]).rotation, expected)
    assert np.isclose(hint.angle_at(hint.last), -2 * np.pi)
    assert np.allclose(t.rep.pose(z[t.base_idx[0]]).homogeneous, pin.XYZQUATToSE3(problem.start_q[:7]).homogeneous)


def test_seeded_noise_is_reproducible():
    problem = load_problem("sideflip")
    t = Transcription(problem).layout
    clean = initial_guess(t)
    a, b = initial_guess(t, sigma=0.1, seed=3), initial_guess(t, sigma=0.1, seed=3)
    c = initial_guess(t, sigma=0.1, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(np.std(a - clean) - 0.1) < 0.01 and abs(np.mean(a - clean)) < 0.01


def synthetic_flip(turns: float):
    """A G1 that rotates its base about y by turns * 2 pi over 40 nodes and lands where it started."""
    problem = load_problem("backflip")
    q = np.tile(problem.target_q, (41, 1))
    for k in range(41):
        rotation = pin.exp3(np.array([0.0, -2 * np.pi * turns * k / 40, 0.0]))
        q[k, 3:7] = pin.Quaternion(rotation).coeffs()
    return problem, q


def fake_result(q, converged=True):
    from lietraj.result import Result

    n = len(q)
    return Result("backflip", "g1", "se3", 0, "", converged, 1, 1, 1, 1, 1, 0.0, 0.0, 0.0, 0.0, n, 0, 0, 0,
                  0.05 * np.arange(n), q, np.zeros((n, 35)), np.zeros((n, 35)), np.zeros((n, 29)), (), np.zeros((n, 0, 3)),
                  np.zeros((n, 0, 3)), np.zeros((n, 0), dtype=bool), np.zeros(0))


def test_flip_is_told_from_a_jump():
    problem, flipping = synthetic_flip(1.0)
    assert np.isclose(accumulated_rotation(flipping, [0, 1, 0]), -2 * np.pi)
    done, angle, inverted = task_outcome(fake_result(flipping), problem)
    assert done and np.isclose(angle, -2 * np.pi) and inverted is None
    _, jumping = synthetic_flip(0.0)
    done, angle, _ = task_outcome(fake_result(jumping), problem)
    assert not done and abs(angle) < 1e-9
    done, _, _ = task_outcome(fake_result(flipping, converged=False), problem)
    assert not done


def test_handstand_needs_the_base_upside_down():
    """The handstand's success asks for the base inverted over most of the hands-only phase."""
    problem = load_problem("handstand")
    first, last = problem.inverted_nodes
    assert problem.schedule[first] == problem.schedule[last - 1] == problem.robot.contact_groups["left_hand"] + problem.robot.contact_groups["right_hand"]
    standing = np.tile(problem.target_q, (problem.n_nodes, 1))
    inverted = standing.copy()
    upside_down = pin.Quaternion(pin.exp3(np.array([0.0, np.pi * 0.9, 0.0]))).coeffs()
    inverted[first + 2 : last - 2, 3:7] = upside_down
    done, angle, fraction = task_outcome(fake_result(inverted), problem)
    assert done and angle is None and fraction > 0.8
    done, _, fraction = task_outcome(fake_result(standing), problem)
    assert not done and fraction == 0.0
    # the paper's task: only the free contact points kept above the ground, its hint, friction, contact warm start
    assert problem.clearance_points == () and problem.mu == 0.6 and problem.formulation.warm_start_contacts == "frame"
    hint = problem.orientation_hint
    assert (hint.first, hint.last, hint.axis, hint.angle, hint.ramp) == (first, last, (0.0, 1.0, 0.0), np.pi, False)
    ours = load_problem("talos-handstand-clearance")  # lietraj's own: every joint origin above the ground, no hint
    assert len(ours.clearance_points) == ours.robot.model.njoints - 1 and ours.orientation_hint is None
    assert ours.inverted_nodes == problem.inverted_nodes and ours.mu == 0.9 and ours.formulation.warm_start_contacts == "stance"


@pytest.fixture(scope="module")
def sideflip():
    """The real side-flip (Go2, 121 nodes) solved with se3 under the study's settings."""
    return run_task("sideflip", "se3")


def test_sideflip_with_se3_flips_and_holds_at_the_nodes(sideflip):
    """The side-flip flips and satisfies every check at the nodes and the boundaries. Beyond the grid its
    flight is not a free fall (docs/verification.md): the verifier says so, by name."""
    record = summary(sideflip)
    assert record["converged"] and record["task_done"], record["message"]
    assert abs(record["flip_angle_rad"]) > 1.8 * np.pi
    assert record["n_nodes"] == 121 and record["iterations"] <= 200
    beyond_grid = {key for key in TOLERANCES if key.startswith(("rollout", "linear", "angular", "com_", "ballistic"))}
    assert record["verify"]["failed"] and not set(record["verify"]["failed"]) - beyond_grid, record["verify"]["failed"]
    assert record["verify"]["not_checked"] == []


def test_sideflip_under_the_average_dynamics_passes_every_check():
    """The same task with the average node dynamics (lietraj's default): a flip that is physically real,
    the flight replayed with its feet landing within 5 cm of the plan's spots."""
    result = run_task("sideflip", "se3", dynamics="average")
    assert result.converged and result.task_done and abs(result.flip_angle_rad) > 1.8 * np.pi
    assert result.verify["passed"], result.verify["failed"]


def test_solve_command_prints_the_most_violated_rows_when_it_fails(tmp_path, capsys):
    """`lietraj solve` stopped before convergence names the worst constraint rows by kind, node and point."""
    from lietraj.cli import main

    task = tmp_path / "stand.toml"
    task.write_text('robot = "tiny"\nh = 0.05\ntarget_displacement = [0.05, 0, 0]\n[[phases]]\n'
                    'contacts = ["left_foot", "right_foot"]\nduration = 0.1\n')
    assert main(["solve", str(task), "--max-iter", "1", "--no-viz", "--quiet", "--out", str(tmp_path / "out")]) == 1
    printed = capsys.readouterr().out
    assert "most violated constraint rows" in printed
    table = printed.split("most violated constraint rows at the last iterate:\n")[1]
    assert table.splitlines()[0].split()[:4] == ["violation", "kind", "node", "point"]
    assert len(table.splitlines()) > 2
