"""Out of reach, said at once: the reach check refuses a flip the limits rule out and passes the verified ones."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from lietraj.cli import main
from lietraj.reach import check_reach, flight_span, free_fall, stance_poses
from lietraj.reach_lp import batch_ratios, first_best, momentum_lp, stance_programmes
from lietraj.tasks import load_problem

VERIFIED_FLIPS = ("g1-backflip-verified", "go2-backflip-verified", "go2-sideflip-verified", "solo12-backflip-verified")
#: Their figures when the check solved one LP at a time (b2c098b; the G1's since its flat feet's dependent contact
#: rows are reduced to a basis): the ratio, the joints' ratio and the binding speed limits the line names (the
#: Solo-12's best pose ties its mirror pose to round-off: the first one's).
FIGURES = {
    "g1-backflip-verified": (42.92511119, 40.12826106, "left_ankle_pitch_joint (37 rad/s), right_ankle_pitch_joint (37 rad/s), "
                             "left_hip_pitch_joint (32 rad/s), left_knee_joint (20 rad/s)"),
    "go2-backflip-verified": (6.67023667, 5.97677110, "RL_thigh_joint (30.1 rad/s), RR_thigh_joint (30.1 rad/s), "
                              "RL_calf_joint (15.7 rad/s), RR_calf_joint (15.7 rad/s) and the contact force limit"),
    "go2-sideflip-verified": (4.28986138, 3.49277182, "FL_calf_joint (15.7 rad/s), RL_calf_joint (15.7 rad/s), "
                              "RL_hip_joint (30.1 rad/s), FL_hip_joint (30.1 rad/s) and the contact force limit"),
    "solo12-backflip-verified": (3.57966563, 2.87209215, "HL_HFE (30 rad/s), FL_HFE (30 rad/s), HR_HFE (30 rad/s) and the "
                                 "contact force limit"),
}


#: bench/flips.py's Go2 back-flip without its lead: four feet on the ground to the take-off and from the touch-down (on
#: the lead's two hind feet alone the body pivots about them at no joint speed, and no speed limit bounds the LP).
GO2_BACK_FLIP = """robot = "go2"
target_displacement = [-0.3, 0.0, 0.0]
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 1.0
[[phases]]
contacts = []
duration = 0.4
[[phases]]
contacts = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
duration = 1.0
[flip]
axis = "pitch"
turns = -1
lead = false
"""


def slowed(tmp_path, velocity: float):
    """The Go2 back-flip with every joint's speed limit cut to ``velocity`` (rad/s) by its [joint_limits]."""
    path = tmp_path / f"go2-back-{velocity:g}.toml"
    path.write_text(GO2_BACK_FLIP + f'[joint_limits]\n"*" = {{ velocity = {velocity} }}\n')
    return path


@pytest.mark.parametrize("name", VERIFIED_FLIPS)
def test_the_shipped_verified_flips_are_within_reach(name):
    """Every shipped flip that verifies passes, with room (docs/verification.md: 3.6 to 27 of what it needs), with
    the figures of one LP at a time (:data:`FIGURES`)."""
    reach = check_reach(load_problem(name))
    assert reach.ratio > 2.0 and reach.joints_ratio > 1.0, reach.line()
    ratio, joints, binding = FIGURES[name]
    assert (reach.ratio, reach.joints_ratio) == pytest.approx((ratio, joints), rel=1e-8) and binding in reach.line()


@pytest.mark.parametrize("name, vertical", [("go2-sideflip-verified", 20.0), ("g1-backflip-verified", 30.0)])
def test_one_lp_for_many_poses_answers_as_one_lp_each(name, vertical):
    """The check solves each side's poses as one block-diagonal LP; on the touch-down poses it gives each pose's t as
    its own LP does (momentum_lp) to round-off, and the same first best pose, t and binding limits (with the impulse
    two of the Go2 side flip's poses tie for the best). No LP fails, also on the G1's flat feet, whose corners' contact
    rows are dependent (HiGHS failed on some of those LPs, each then counted as t = 0)."""
    problem = load_problem(name)
    _, touch_down = flight_span(problem)
    points, axis = problem.schedule[touch_down], np.asarray(problem.flip_axis, dtype=float)
    qs = [q for q, _ in stance_poses(problem, problem.target_q, points, axis)]
    needs = [(vertical, 0.0)] * len(qs)
    for hbar in (0.02, 0.0):
        alone = [momentum_lp(problem, q, points, hbar, need, axis, -1.0, True) for q, need in zip(qs, needs)]
        assert all(binding != "no pose that holds the feet" for _, binding in alone)
        programmes = [pair[0] for pair in stance_programmes(problem, qs, points, (hbar,), needs, axis, -1.0, True)]
        assert batch_ratios(problem, programmes) == pytest.approx([t for t, _ in alone], rel=1e-8)
        first = int(np.argmax([t for t, _ in alone]))
        assert first_best(problem, programmes) == (first, *alone[first])


def test_a_flip_with_its_joints_slowed_to_half_a_radian_a_second_is_out_of_reach_in_one_line(tmp_path):
    """The Go2 back-flip (6.77 at its URDF's limits) with every joint at 0.5 rad/s: refused, the figures named."""
    with pytest.raises(ValueError) as error:
        check_reach(load_problem(slowed(tmp_path, 0.5)))
    line = str(error.value)
    figures = re.match(r"flip out of reach: its 0\.425 s flight needs at (take-off|touch-down) (\d+\.\d) N s vertical and "
                       r"(\d+\.\d) N m s about the axis; the joint speed and contact force limits give at most (\d\.\d\d) of that "
                       r"\(best pose: .*\), bound by (.+) \(lietraj solve --no-reach-check solves it anyway\)$", line)
    assert figures and "\n" not in line, line
    vertical, angular, ratio = (float(figures[i]) for i in (2, 3, 4))
    assert 15 < vertical < 25 and angular > 0 and ratio < 1  # the Go2: 16 kg at its rise speed, landing crouched, less the 0.2 m/s tolerance
    assert "speed limits" in figures[5] or "force limit" in figures[5]


def test_without_the_impulse_the_reach_scales_with_the_speed_limits(tmp_path):
    """With no node's impulse (hbar 0) the LP's momentum comes from the joints' speeds with the feet at rest, so
    doubling every speed limit doubles t at a pose; the impulse adds to it."""
    ratios = []
    for velocity in (2.0, 4.0):
        problem = load_problem(slowed(tmp_path, velocity))
        take_off, _ = flight_span(problem)
        points = problem.schedule[take_off]
        ratios.append([momentum_lp(problem, problem.start_q, points, hbar, (20.0, 2.0), np.array([0.0, 1.0, 0.0]), -1.0, False)[0]
                       for hbar in (0.0, 0.025)])
    (slow, slow_impulse), (fast, _) = ratios
    assert 0 < slow and fast == pytest.approx(2 * slow, rel=1e-6)
    assert slow_impulse > slow


def test_the_flight_needs_follow_the_transcription_s_free_fall():
    """From node K at the rise speed, the semi-implicit Euler free fall over the problem's own steps (v_{k+1} =
    v_k - g hbar_k, z_{k+1} = z_k + h_k v_{k+1}) ends dz up at node L, arriving at v0 - g S."""
    problem = load_problem("solo12-backflip-verified")
    take_off, touch_down = flight_span(problem)
    assert not problem.schedule[take_off + 1] and problem.schedule[take_off] and problem.schedule[touch_down]
    d1, d2, fall = free_fall(problem, take_off, touch_down)
    g, dz = 9.81, 0.05
    v0 = (dz + g * d2) / d1
    z, v = 0.0, v0
    for k in range(take_off, touch_down):
        if k > take_off:
            v -= g * (problem.steps[k - 1] + problem.steps[k]) / 2
        z += problem.steps[k] * v
    assert z == pytest.approx(dz, abs=1e-12) and v == pytest.approx(v0 - g * fall, abs=1e-12)


def test_lietraj_solve_says_out_of_reach_before_the_solve_and_no_reach_check_skips_it(tmp_path, capsys):
    """Exit 2 with the one line and nothing written; with --no-reach-check the next check speaks instead."""
    task, out = slowed(tmp_path, 0.5), tmp_path / "out"
    assert main(["solve", str(task), "--out", str(out), "--no-viz", "--quiet"]) == 2
    error = capsys.readouterr().err
    assert re.match(r"lietraj: error: flip out of reach: .* give at most 0\.\d\d of that", error) and error.count("\n") == 1
    assert not out.exists()
    missing = tmp_path / "none.npz"
    assert main(["solve", str(task), "--out", str(out), "--no-reach-check", "--warm-start", str(missing)]) == 2
    assert "reach" not in capsys.readouterr().err


def test_the_stance_poses_hold_the_feet_on_their_spots():
    """Every pose the check reads keeps the take-off's contact points where the start puts them (1e-4 m)."""
    problem = load_problem("go2-backflip-verified")
    robot = problem.robot
    model, data = robot.model, robot.model.createData()
    points = problem.schedule[flight_span(problem)[0]]
    ids = [robot.frame_id(point) for point in points]
    pin.framesForwardKinematics(model, data, problem.start_q)
    spots = np.array([data.oMf[i].translation for i in ids])
    poses = stance_poses(problem, problem.start_q, points, np.array([0.0, 1.0, 0.0]))
    assert len(poses) > 20 and len({round(tilt, 3) for _, tilt in poses}) > 3
    for q, _ in poses:
        pin.framesForwardKinematics(model, data, q)
        assert np.abs(np.array([data.oMf[i].translation for i in ids]) - spots).max() < 1e-4
        assert np.all(q[7:] >= model.lowerPositionLimit[7:]) and np.all(q[7:] <= model.upperPositionLimit[7:])


def test_a_flight_whose_durations_are_decisions_is_not_judged():
    """With free durations the needs have no one flight time: the check declines in one line, naming the way past."""
    with pytest.raises(ValueError, match=r"needs fixed phase durations.*--no-reach-check"):
        check_reach(load_problem("go2-backflip-verified", free_durations=0.1))
