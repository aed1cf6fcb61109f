"""A flip as one table: ``[flip]`` generates the keys and steps of the verified flips; the file's keys win."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lietraj.formulation import Costs
from lietraj.problem import HintSpec
from lietraj.tasks import load_problem, read_task

FEET = '["left_foot", "right_foot"]'


def flip_file(tmp_path, flip='axis = "pitch"\nturns = -1', top="", stance=1.0, flight=0.4, robot="tiny", feet=FEET, extra=""):
    """A stance, a flight and a stance, with a [flip] table: a flip in as few lines as a user writes it."""
    path = tmp_path / "flip.toml"
    path.write_text(f'robot = "{robot}"\ntarget_displacement = [-0.5, 0.0, 0.0]\n{top}\n'
                    f"[[phases]]\ncontacts = {feet}\nduration = {stance}\n[[phases]]\ncontacts = []\nduration = {flight}\n"
                    f"[[phases]]\ncontacts = {feet}\nduration = {stance}\n[flip]\n{flip}\n{extra}")
    return path


def test_flip_table_generates_the_rows_steps_hint_and_success(tmp_path):
    """The defaults of flat feet without a lead (tiny's two-point feet, as the G1's four corners): steps 0.05 / 0.02 (0.3 s on
    either side and in flight), the stances split where the step changes, the turning warm start, the
    upside-down row at the flight's middle node, the flip plane, the success check and a turn of -2 pi over the
    flight in the warm start, every joint origin but a flat foot's leg's above the ground, w_a = 1e-6."""
    no_lead = 'axis = "pitch"\nturns = -1\nlead = false'
    spec = read_task(flip_file(tmp_path, flip=no_lead))
    assert [(bool(p.contacts), p.duration, p.h) for p in spec.phases] == [
        (True, 0.7, 0.05), (True, 0.3, 0.02), (False, 0.4, 0.02), (True, 0.3, 0.02), (True, 0.7, 0.05)]
    assert spec.h == 0.05 and spec.upside_down_phase == 2 and spec.flip_tilt == 0.26
    assert spec.hint == HintSpec(2, -2 * np.pi, (0.0, 1.0, 0.0)) and spec.success.flip_axis == (0.0, 1.0, 0.0)
    assert spec.body_clearance is None and spec.costs == Costs(w_a=1e-6) and spec.formulation.contact_rows == "independent"
    assert spec.flip.even_steps and spec.flip.lead is None and spec.formulation.warm_start_flight == "turning"
    problem = load_problem(flip_file(tmp_path, flip=no_lead))
    flight = [k for k, active in enumerate(problem.schedule) if not active]
    assert flight == list(range(29, 49)) and problem.upside_down_nodes == (39,)
    assert np.allclose(problem.steps, [0.05] * 14 + [0.02] * 50 + [0.05] * 14)
    assert problem.flip_plane == ((0.0, 1.0, 0.0), 0.26) and problem.orientation_hint.first == 29
    assert problem.clearance_points == ("root_joint_origin", "shoulder_origin")  # not the legs of the flat feet (toe, heel)


def test_point_feet_keep_the_verified_flips_steps_and_still_warm_start_about_pitch_and_take_even_steps_about_roll(tmp_path):
    """The Go2's point feet about pitch: 0.025 s for 0.3 s on either side, 0.0125 s in flight, the study's still warm
    start; about roll (a side flip), and about a vector nearer roll than pitch, the even 0.02 s steps and the turning
    warm start."""
    feet = '["FL_foot", "FR_foot", "RL_foot", "RR_foot"]'
    spec = read_task(flip_file(tmp_path, robot="go2", feet=feet, flip='axis = "pitch"\nturns = -1\nlead = false'))
    assert [(bool(p.contacts), p.duration, p.h) for p in spec.phases] == [
        (True, 0.7, 0.05), (True, 0.3, 0.025), (False, 0.4, 0.0125), (True, 0.3, 0.025), (True, 0.7, 0.05)]
    assert not spec.flip.even_steps and spec.formulation.warm_start_flight == "still"
    for axis in ('"roll"', "[1.0, 0.5, 0.0]"):
        spec = read_task(flip_file(tmp_path, robot="go2", feet=feet, flip=f"axis = {axis}\nturns = -1\nlead = false"))
        assert [(bool(p.contacts), p.h) for p in spec.phases] == [(True, 0.05), (True, 0.02), (False, 0.02), (True, 0.02), (True, 0.05)]
        assert spec.flip.even_steps and spec.formulation.warm_start_flight == "turning"


def test_flip_table_builds_the_hand_written_g1_back_flip(tmp_path):
    """With the old file's own w_q, clearance, steps and warm start, the table builds the problem the hand-written
    g1-backflip-verified (before [flip]) stated: its steps, schedule, rows and hint."""
    limits = ('[joint_limits]\n"*_ankle_*_joint" = { effort = 50.0, velocity = 37.0 }\n'
              '"waist_roll_joint" = { effort = 50.0, velocity = 37.0 }\n"waist_pitch_joint" = { effort = 50.0, velocity = 37.0 }\n')
    table = load_problem(flip_file(tmp_path, robot="g1", flip='axis = "pitch"\nturns = -1\nflight_step = 0.0125\naround_steps = [[0.3, 0.025]]\nlead = false',
                                   top='w_q = 1e-9\nbody_clearance = ["*_elbow_joint", "*_wrist_*"]\nwarm_start_flight = "still"', extra=limits))
    phases = "".join(f"[[phases]]\ncontacts = {FEET if contact else '[]'}\nduration = {duration}\nh = {h}\n" for contact, duration, h in
                     ((1, 0.5, 0.05), (1, 0.2, 0.05), (1, 0.3, 0.025), (0, 0.4, 0.0125), (1, 0.3, 0.025), (1, 0.7, 0.05)))
    old = tmp_path / "old.toml"
    old.write_text('robot = "g1"\nh = 0.05\ntarget_displacement = [-0.5, 0.0, 0.0]\nw_q = 1e-9\nw_a = 1e-6\n'
                   'body_clearance = ["*_elbow_joint", "*_wrist_*"]\nupside_down_phase = 3\ncontact_rows = "independent"\n'
                   'flip_tilt = 0.26\n' + phases + '[orientation_hint]\nphase = 3\naxis = [0.0, 1.0, 0.0]\nangle = -6.283185307179586\n'
                   '[success]\nflip_axis = [0.0, 1.0, 0.0]\n' + limits)
    hand = load_problem(old)
    assert np.allclose(table.steps, hand.steps) and table.schedule == hand.schedule
    for field in ("upside_down_nodes", "flip_plane", "orientation_hint", "clearance_points", "costs", "formulation"):
        assert getattr(table, field) == getattr(hand, field), field
    assert np.array_equal(table.flip_axis, hand.flip_axis) and np.array_equal(table.robot.model.effortLimit, hand.robot.model.effortLimit)


def test_keys_the_file_sets_override_the_flip(tmp_path):
    top = ('h = 0.04\nflip_tilt = 0.2\nw_a = 1e-4\nbody_clearance = false\ncontact_rows = "all"\nupside_down_phase = 0\nwarm_start_flight = "ballistic"\n'
           '[orientation_hint]\nphase = 1\nangle = 1.0\n[success]\nflip_axis = [1.0, 0.0, 0.0]\n')
    path = flip_file(tmp_path, flip='axis = [0.0, 2.0, 0.0]\nturns = 1\nflight_step = 0.02\naround_steps = [[0.12, 0.01], [0.2, 0.02]]\nlead = false',
                     stance=0.4)
    text = path.read_text().replace("[[phases]]", top + "[[phases]]", 1)
    path.write_text(text.replace("duration = 0.4\n[[phases]]", "duration = 0.4\nh = 0.1\n[[phases]]", 1))
    spec = read_task(path)
    assert [(p.duration, p.h) for p in spec.phases] == [(0.4, 0.1), (0.4, 0.02), (0.12, 0.01), (0.2, 0.02), (0.08, 0.04)]
    assert (spec.h, spec.flip_tilt, spec.costs.w_a, spec.body_clearance, spec.formulation.contact_rows) == (0.04, 0.2, 1e-4, False, "all")
    assert spec.upside_down_phase == 0 and spec.hint == HintSpec(1, 1.0) and spec.success.flip_axis == (1.0, 0.0, 0.0)
    assert spec.flip.axis == (0.0, 1.0, 0.0) and spec.flip.angle == 2 * np.pi and spec.formulation.warm_start_flight == "ballistic"


def test_a_lead_sends_the_feet_the_turn_lifts_off_first_and_leaves_at_rest(tmp_path):
    """``lead``: over the last 0.15 s before the flight only the feet the turn lowers stay, a back-flip's hind feet and
    a front flip's front feet, with the keys that make the Go2 flips run in MuJoCo; a key the file sets wins, and a
    key that names a phase counts the file's phases."""
    feet = '["FL_foot", "FR_foot", "RL_foot", "RR_foot"]'
    for turns, staying in ((-1, ("RL_foot", "RR_foot")), (1, ("FL_foot", "FR_foot"))):
        spec = read_task(flip_file(tmp_path, robot="go2", feet=feet, flip=f'axis = "pitch"\nturns = {turns}\nlead = 0.15'))
        assert [(p.contacts if len(p.contacts) < 4 else "all", p.duration, p.h) for p in spec.phases] == [
            ("all", 0.7, 0.05), ("all", 0.15, 0.025), (staying, 0.15, 0.025), ((), 0.4, 0.0125), ("all", 0.3, 0.025), ("all", 0.7, 0.05)]
        assert spec.upside_down_phase == 3 and spec.hint.phase == 3
        assert (spec.formulation.take_off, spec.formulation.friction_cone, spec.costs.w_q, spec.clearance_margin) == ("at_rest", "inscribed", 1e-3, 0.03)
        assert spec.controller is None  # point feet: auto's rule (lqr-balance at rest)
    spec = read_task(flip_file(tmp_path, robot="go2", feet=feet, flip='axis = "pitch"\nturns = -1\nlead = 0.15',
                               top='take_off = "free"\ncontroller = "lqr"\n[success]\ninverted_phase = 1'))
    assert spec.formulation.take_off == "free" and spec.success.inverted_phase == 3 and spec.controller == "lqr"


def test_without_the_key_a_flip_leads_by_0_15_s_on_its_steps_where_the_task_can_take_it(tmp_path):
    """The default lead: 0.15 s on a pitch flip's 0.025 s steps, 0.16 s on the even 0.02 s ones (a side flip, flat feet),
    a whole number of a stance's own h; none where the stance before the flight is not longer, is free, or has no point
    the turn lifts (tiny's toes 15 mm ahead of its centre of mass, one foot down), and ``lead = false`` opts out; ``lead = true`` is an error."""
    feet = '["FL_foot", "FR_foot", "RL_foot", "RR_foot"]'
    leads = {(robot, axis): read_task(flip_file(tmp_path, robot=robot, feet=f, flip=f'axis = "{axis}"\nturns = -1')).flip.lead
             for robot, f in (("go2", feet), ("g1", FEET)) for axis in ("pitch", "roll")}
    assert leads == {("go2", "pitch"): 0.15, ("go2", "roll"): 0.16, ("g1", "pitch"): 0.16, ("g1", "roll"): 0.16}
    assert read_task(flip_file(tmp_path, robot="go2", feet=feet)).phases[2].contacts == ("RL_foot", "RR_foot")
    path = flip_file(tmp_path, flip='axis = "roll"\nturns = -1')
    path.write_text(path.read_text().replace("duration = 1.0\n", "duration = 1.0\nh = 0.1\n", 1))
    assert read_task(path).flip.lead == 0.2 and [p.duration for p in read_task(path).phases][:2] == [0.8, 0.2]
    path.write_text(flip_file(tmp_path, flip='axis = "roll"\nturns = -1').read_text().replace("duration = 1.0", "duration = [0.8, 1.2]", 1))
    for none in (flip_file(tmp_path, stance=0.16, flip='axis = "roll"\nturns = -1'), path, flip_file(tmp_path), flip_file(tmp_path, flip='axis = "roll"\nturns = -1', feet='["left_foot"]'),
                 flip_file(tmp_path, flip='axis = "pitch"\nturns = -1\nlead = false')):
        spec = read_task(none)
        assert spec.flip.lead is None and spec.formulation.take_off != "at_rest", none.read_text()
    with pytest.raises(ValueError, match=r"flip.lead must be a number of seconds, or false for none"):
        read_task(flip_file(tmp_path, flip='axis = "pitch"\nturns = -1\nlead = true'))
    path = flip_file(tmp_path, robot="go2", feet=feet)
    path.write_text(path.read_text()[::-1].replace("0.1 = noitarud", "10.1 = noitarud", 1)[::-1])  # the landing's 0.71 s at 0.05 s
    with pytest.raises(ValueError, match=r"phases\[2\]: its 0.71 s from 0.3 to 1.01 s after the flight"):  # the file's index
        read_task(path)


def test_a_flat_foot_leads_with_the_points_the_turn_lifts_and_pushes_off_the_others(tmp_path):
    """The G1's pitch flip: each flat foot's toe corners (a back-flip) or heel corners (a front flip) leave first,
    and the lead holds the other corners alone, on the nodes as in the phases; a roll flip's feet stay groups."""
    corners = [f"{side}_foot_contact_{i}" for side in ("left", "right") for i in range(4)]
    for turns, staying in ((-1, (2, 3, 6, 7)), (1, (0, 1, 4, 5))):
        path, points = flip_file(tmp_path, robot="g1", flip=f'axis = "pitch"\nturns = {turns}\nlead = 0.1'), tuple(corners[i] for i in staying)
        assert [(p.contacts, p.duration) for p in read_task(path).phases][1:3] == [(("left_foot", "right_foot"), 0.2), (points, 0.1)]
        assert sorted(set(load_problem(path).schedule), key=len) == [(), points, tuple(corners)]
        spec = read_task(path)
        assert (spec.controller, spec.formulation.contact_rows, spec.costs.w_q, spec.max_iter) == ("balance", "all", 3e-3, 400)
        assert spec.flip.flight_step == 0.01 and spec.phases[3].h == 0.01  # flat feet with a lead: what made the G1's run
    spec = read_task(flip_file(tmp_path, robot="g1", flip='axis = "roll"\nturns = -1\nlead = 0.1'))
    assert spec.phases[2].contacts == ("left_foot",)


def test_a_phase_may_hold_single_contact_points_each_once(tmp_path):
    path = flip_file(tmp_path, feet='["left_heel", "right_foot"]')
    assert set(load_problem(path).schedule) == {(), ("left_heel", "right_toe", "right_heel")}
    for feet, message in (('["left_foot", "left_heel"]', r"lists contact group\(s\) or point\(s\) \['left_heel'\] more than once"),
                          ('["left_sole"]', r"unknown contact group\(s\) \['left_sole'\]")):
        with pytest.raises(ValueError, match=message):
            load_problem(flip_file(tmp_path, feet=feet))


def test_no_bands_around_the_flight_make_one_step_outside_it(tmp_path):
    spec = read_task(flip_file(tmp_path, flip='axis = "roll"\nturns = -1\nflight_step = 0.05\naround_steps = []\nlead = false'))
    assert [(p.duration, p.h) for p in spec.phases] == [(1.0, 0.05), (0.4, 0.05), (1.0, 0.05)]
    assert spec.hint == HintSpec(1, -2 * np.pi, (1.0, 0.0, 0.0))


BAD_FLIPS = {
    "yaw axis": ('axis = "yaw"\nturns = -1', 'flip.axis must be "pitch", "roll" or a vector'),
    "vertical axis": ("axis = [0.1, 0.0, 1.0]\nturns = -1", "within 45 degrees of the vertical"),
    "two turns": ('axis = "pitch"\nturns = 2', "flip.turns must be 1 or -1"),
    "no turns": ('axis = "pitch"', r"flip: missing key 'turns'"),
    "unknown key": ('axis = "pitch"\nturns = 1\nheight = 1', r"flip: unknown key 'height'"),
    "a stance": ('axis = "pitch"\nturns = 1\nphase = 0', r"flip.phase must be the index of a flight phase \(contacts = \[\]\): \[1\], got 0"),
    "bad bands": ('axis = "pitch"\nturns = 1\naround_steps = [0.3, 0.025]', r"flip.around_steps must be a list of \[seconds, step\] pairs"),
    "lead too long": ('axis = "pitch"\nturns = -1\nlead = 1.0', r"flip.lead = 1 s must be shorter than the fixed duration of the stance before the flight \(phases\[0\]\)"),
    "lead off the steps": ('axis = "roll"\nturns = -1\nlead = 0.15', r"flip.lead = 0.15 s is not a whole number of the 0.02 s steps before "
                                                                     r"the flight \(flip.around_steps\): use 0.14 or 0.16"),
    "not whole": ('axis = "pitch"\nturns = 1\naround_steps = [[0.31, 0.025]]', r"phases\[0\]: its 0.31 s from 0 to 0.31 s before the flight take \[flip\]'s step 0.025 s, not a whole number"),
}


def test_a_lead_needs_points_on_both_sides_of_the_turn(tmp_path):
    """A roll flip's lead with one foot down: every point trails, none can lead."""
    with pytest.raises(ValueError, match=r"flip.lead: the stance before the flight needs contact points ahead of the centre of mass "
                                         r"along the turn and behind it, 0.02 m or more; along the turn they lie at left_toe -0.1"):
        read_task(flip_file(tmp_path, flip='axis = "roll"\nturns = -1\nlead = 0.1', feet='["left_foot"]'))


@pytest.mark.parametrize("case", list(BAD_FLIPS))
def test_a_bad_flip_table_gives_one_clear_error(tmp_path, case):
    flip, message = BAD_FLIPS[case]
    with pytest.raises(ValueError, match=message) as error:
        read_task(flip_file(tmp_path, flip=flip))
    assert "flip.toml" in str(error.value) and "\n" not in str(error.value)


def test_a_key_cannot_name_a_phase_the_flip_splits(tmp_path):
    with pytest.raises(ValueError, match="success.inverted_phase names phase 0, which \\[flip\\] splits"):
        read_task(flip_file(tmp_path, extra="[success]\ninverted_phase = 0\n"))
    path = flip_file(tmp_path, flip='axis = "pitch"\nturns = -1')
    path.write_text(path.read_text().replace("duration = 0.4\n", "duration = 0.4\n[[phases]]\ncontacts = []\nduration = 0.2\n", 1))
    with pytest.raises(ValueError, match=r"flip.phase: give the flight phase's index; the phases have 2 flights \[1, 2\]"):
        read_task(path)
    path.write_text(flip_file(tmp_path).read_text().replace("contacts = []", 'contacts = ["left_foot"]'))
    with pytest.raises(ValueError, match=r"flip needs a flight phase \(contacts = \[\]\)"):
        read_task(path)


def test_a_flip_keeps_every_joint_but_a_flat_foot_s_leg_above_the_ground():
    """The G1 (four-corner feet): the base, the waist and the arms; the Go2 (point feet): every joint."""
    from lietraj.flip import flip_clearance
    from lietraj.robots import load_robot

    g1 = flip_clearance(load_robot("g1"))
    assert g1[:4] == ("root_joint", "waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint") and len(g1) == 18
    assert not [joint for joint in g1 if "hip" in joint or "knee" in joint or "ankle" in joint]
    go2 = load_robot("go2")
    assert flip_clearance(go2) == tuple(go2.model.names)[1:]


def _bench_flips():
    """bench/flips.py, the flip matrix, as a module."""
    spec = importlib.util.spec_from_file_location("flips", Path(__file__).parents[1] / "bench" / "flips.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_flip_matrix_s_files_state_only_the_task(tmp_path):
    """Each flip of bench/flips.py reads as a [flip] of its axis and turn, in at most 25 lines besides its
    [robot] tables; anymal_c_fast is ANYmal C with only its joints' speed limit raised, to 30 rad/s."""
    from lietraj.flip import AXES

    flips = _bench_flips()
    for robot in flips.ROBOTS:
        for flip, (axis, turns, _) in flips.FLIPS.items():
            path = tmp_path / f"{robot}-{flip}.toml"
            path.write_text(flips.flip_task(robot, flip))
            spec = read_task(path)
            assert (spec.flip.axis, spec.flip.turns) == (AXES[axis], turns), (robot, flip)
            in_robot, lines = False, 0
            for line in path.read_text().splitlines():
                in_robot = line.startswith("[robot") or (in_robot and not line.startswith("["))
                lines += not in_robot
            assert lines <= 25, (robot, flip, lines)
    slow, fast = (load_problem(tmp_path / f"{robot}-back.toml").robot.model for robot in ("anymal_c", "anymal_c_fast"))
    assert np.all(slow.velocityLimit[6:] == 7.5) and np.all(fast.velocityLimit[6:] == 30.0)
    assert np.array_equal(slow.effortLimit, fast.effortLimit)
