"""The verifier: a sound small hop passes every check; fabricated trajectories each fail for their own reason."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pinocchio as pin
import pytest

import lietraj
from lietraj import load_robot
from lietraj.links import CLEARANCE_MARGIN, LINK_RADIUS, clearance_heights, link_ends
from lietraj.transcription import Transcription
from lietraj.verify import DRIFT_THRESHOLD, TOLERANCES, verify

from conftest import go2_hop_problem


@functools.cache
def go2():
    return load_robot("go2")


@pytest.fixture
def hop(go2_hop):
    return go2_hop


def copy(result, **changes):
    arrays = {name: np.array(getattr(result, name)) for name in ("q", "v", "a", "tau", "forces", "positions", "in_contact", "start_q", "target_q")}
    return dataclasses.replace(result, **(arrays | changes))


def consistent_velocities(result):
    """v and a recomputed from q with the transcription's scheme (so that only the motion itself is wrong)."""
    model, h = go2().model, result.times[1] - result.times[0]
    result.v[1:] = [pin.difference(model, q0, q1) / h for q0, q1 in zip(result.q[:-1], result.q[1:])]
    result.a[:-1] = (result.v[1:] - result.v[:-1]) / h
    return result


def flight_nodes(result):
    return np.flatnonzero(~result.in_contact.any(axis=1))


def test_sound_hop_passes_every_check(hop):
    report = verify(hop, go2())
    assert report["passed"] and report["failed"] == [] and report["not_checked"] == [], report
    assert set(TOLERANCES) <= set(report) and set(DRIFT_THRESHOLD) <= set(report)
    assert report["drift_position_m"] < 1e-6 and report["drift_rotation_rad"] < 1e-6  # se3 integrates exactly
    assert report["friction_excess"] <= 0.0 and report["force_bound_excess"] <= 0.0


def teleport(r):
    r.q[flight_nodes(r)[3] :, 0] += 0.05  # the base jumps 5 cm forward between two nodes, velocities unchanged
    return r


def over_high(r):
    flight = flight_nodes(r)
    s = np.linspace(0.0, 1.0, len(flight) + 2)[1:-1]
    r.q[flight, 2] += 0.3 * 4 * s * (1 - s)  # 30 cm higher mid-flight, q, v, a consistent with each other
    return consistent_velocities(r)


def pull(r):
    k = 3
    r.forces[k, 0] = (0.0, 0.0, -20.0)  # a foot pulling the ground down
    return r


def past_limit(r):
    model = go2().model
    r.q[5:9, 8] = model.upperPositionLimit[8] + 0.1  # a thigh 0.1 rad past its limit
    return consistent_velocities(r)


def miss_target(r):
    r.target_q[0] += 0.05  # the problem's target is 5 cm further than where the motion ends
    return r


def slide(r):
    stance = np.arange(1, flight_nodes(r)[0])
    r.q[stance, 1] += 0.002 * np.arange(1, len(stance) + 1)  # the whole robot, feet with it, slides sideways
    r.q[stance[-1] + 1 :, 1] += 0.002 * len(stance)
    return consistent_velocities(r)


def fast_joint(r):
    r.v[6, 6] = go2().model.velocityLimit[6] + 1.0
    return r


def weak_torques(r):
    r.tau[flight_nodes(r)] *= 0.5  # the flight's torques halved: they no longer move the legs as planned
    return r


def swing_unanswered(r):
    """In flight a hip swings out and back while the base keeps its planned motion (torques recomputed, so
    only the base rows know): the base should have turned the other way."""
    flight = flight_nodes(r)
    s = np.linspace(0.0, 1.0, len(flight) + 2)[1:-1]
    r.q[flight, 7] += 0.6 * np.sin(np.pi * s)  # FL hip abduction
    r = consistent_velocities(r)
    model, data = go2().model, go2().model.createData()
    r.tau[:] = [pin.rnea(model, data, q, v, a)[6:] for q, v, a in zip(r.q, r.v, r.a)]
    return r


def bad_start(r):
    r.start_q[2] += 0.02
    return r


def still_moving(r):
    r.v[-1, 0] = 0.05
    return r


def spin(r):
    flight = flight_nodes(r)
    r.v[flight[1] : flight[-1], 3] += 2.0  # a roll rate in flight that the configurations never show
    r.a[flight[1] - 1] += 2.0 / 0.02 * np.eye(r.v.shape[1])[3]
    r.a[flight[-1] - 1] -= 2.0 / 0.02 * np.eye(r.v.shape[1])[3]
    return r


def phantom_force(r):
    r.forces[flight_nodes(r)[1], 0] = (0.0, 0.0, 50.0)  # 50 N on a foot in mid-flight, which no row reads
    return r


def moved_position(r):
    r.positions[2, 0, 0] += 0.02  # a stance point recorded 2 cm from where q puts it
    return r


@pytest.mark.parametrize(
    "fabricate, key",
    [(teleport, "com_acceleration"), (over_high, "ballistic_flight"), (pull, "friction_excess"),
     (past_limit, "joint_position_excess"), (miss_target, "target_position"), (slide, "slip"),
     (fast_joint, "joint_velocity_excess"), (weak_torques, "torque_mismatch"),
     (swing_unanswered, "rollout_base_rotation"), (bad_start, "start_position"),
     (still_moving, "end_velocity"), (spin, "angular_momentum"), (phantom_force, "force_off_contact"),
     (moved_position, "position_mismatch")],
)
def test_fabricated_trajectory_fails_for_its_own_reason(hop, fabricate, key):
    sound = verify(hop, go2())
    report = verify(fabricate(copy(hop)), go2())
    assert not report["passed"] and key in report["failed"], (key, report["failed"])
    assert report[key] > TOLERANCES[key] >= sound[key]


def creep(r, per_node=0.09e-3):
    """Over the landing stance the whole robot creeps sideways ``per_node`` m per node, its feet with it
    (the configurations and the recorded contact positions; no velocity or force shows it)."""
    landed = np.arange(flight_nodes(r)[-1] + 1, len(r.times))
    shift = per_node * np.arange(len(landed))
    r.q[landed, 1] += shift
    r.positions[landed, :, 1] += shift[:, None]
    return r


def test_a_creep_within_the_slip_per_step_fails_over_the_stance(hop):
    """0.09 mm per node passes every per-step check (slip's 0.1 mm among them) and every other check: the
    verifier before the creep check passed it. Over the 11 nodes of the landing it adds up to 0.9 mm."""
    landed = len(hop.times) - 1 - flight_nodes(hop)[-1]
    assert landed == 11
    report = verify(creep(copy(hop)), go2())
    assert report["failed"] == ["creep"]
    assert report["slip"] == pytest.approx(0.09e-3, rel=1e-3) and report["creep"] == pytest.approx(0.09e-3 * (landed - 1), rel=1e-3)
    assert verify(creep(copy(hop), per_node=0.9e-5), go2())["passed"]  # 0.09 mm in all: within the creep tolerance


def lowest_link_end(q):
    """m, the lowest origin of a joint that ends a link capsule (:func:`lietraj.links.link_ends`), at q."""
    model, data = go2().model, go2().model.createData()
    pin.forwardKinematics(model, data, q)
    return min(data.oMi[j].translation[2] for j in link_ends(go2()))


def test_a_link_in_the_ground_fails_where_every_joint_origin_is_above_it(hop):
    """Over the flight the whole robot is lowered until a link end is 1 cm above the ground: every joint
    origin is above it, but that link's 2 cm capsule (the simulator's) is 1 cm in it."""
    flight = flight_nodes(hop)
    lowest = min(lowest_link_end(q) for q in hop.q[flight])
    lowered = copy(hop)
    lowered.q[flight, 2] -= lowest - 0.01
    report = verify(lowered, go2())
    assert "link_below_ground" in report["failed"] and report["link_below_ground"] == pytest.approx(LINK_RADIUS - 0.01)
    assert report["body_below_ground"] == 0.0
    assert verify(hop, go2())["link_below_ground"] <= 0.0


def test_clearance_rows_keep_link_ends_a_capsule_radius_up():
    """A body clearance bounds each joint origin that ends a link at LINK_RADIUS + CLEARANCE_MARGIN, and the G1's ankle roll
    joint (inside the foot, no capsule) at the ground; free contact points stay at 0."""
    g1 = load_robot("g1")
    points = g1.joint_origin_points()
    heights = dict(zip(points, clearance_heights(g1, points)))
    assert heights["left_knee_joint_origin"] == heights["root_joint_origin"] == LINK_RADIUS + CLEARANCE_MARGIN
    assert heights["left_ankle_roll_joint_origin"] == 0.0
    feet = tuple(go2().contact_groups)
    problem = lietraj.build_problem(go2(), "se3", [lietraj.Phase(feet, 0.1), lietraj.Phase((), 0.1), lietraj.Phase(feet, 0.1)],
                                    h=0.05, body_clearance=["*_calf_joint"])
    t = Transcription(problem)
    bounds = {label.point: t.constraint_lower[label.start] for label in t.rows_of("clearance", node=3)}
    assert {name: bounds[name] for name in problem.clearance_points} == dict.fromkeys(problem.clearance_points, LINK_RADIUS + CLEARANCE_MARGIN)
    assert [bounds[name] for name in go2().contact_points] == [0.0] * 4


def test_teleport_and_over_high_hop_are_caught_beyond_the_grid(hop):
    """Neither needs the node-by-node equations: the CoM from q alone and the rollout see them."""
    report = verify(teleport(copy(hop)), go2())
    assert {"com_acceleration", "ballistic_flight", "rollout_base_position"} <= set(report["failed"])
    report = verify(over_high(copy(hop)), go2())
    assert {"ballistic_flight", "com_acceleration", "rollout_base_position", "linear_momentum"} <= set(report["failed"])


def test_flight_replay_tracks_the_joints_and_leaves_the_base_free(hop):
    """The replay's joint feedback adds little to a sound plan's torques and makes up halved ones (the legs
    still move as planned, and the base with them), but cannot turn the base for a swing it did not answer."""
    sound, weak = verify(hop, go2()), verify(weak_torques(copy(hop)), go2())
    flight_torque = np.abs(hop.tau[flight_nodes(hop)]).max()
    assert sound["rollout_feedback_torque"] < 0.1 * flight_torque
    assert weak["rollout_feedback_torque"] > 0.3 * flight_torque
    assert weak["rollout_base_rotation"] <= TOLERANCES["rollout_base_rotation"]
    swung = verify(swing_unanswered(copy(hop)), go2())
    assert swung["rollout_base_rotation"] > 5 * TOLERANCES["rollout_base_rotation"]


def test_problem_mu_and_force_limit_are_the_ones_checked(hop):
    assert hop.friction_coefficient == 0.9 and np.isclose(hop.force_limit, 1.5 * go2_hop_problem().weight)
    assert "friction_excess" in verify(copy(hop, friction_coefficient=0.01), go2())["failed"]
    assert "force_bound_excess" in verify(copy(hop, force_limit=10.0), go2())["failed"]


def test_node_checks_read_the_plan_in_its_own_dynamics(hop):
    """The hop is planned with the average dynamics (the default); read as the node form, the same arrays leave a
    residual base wrench and torque mismatch: the node checks use the form the result names."""
    assert hop.dynamics == "average"
    assert {"base_wrench", "torque_mismatch"} <= set(verify(copy(hop, dynamics="node"), go2())["failed"])
    assert verify(copy(hop, dynamics=None), go2())["base_wrench"] == verify(copy(hop, dynamics="node"), go2())["base_wrench"]
    with pytest.raises(ValueError, match="dynamics must be one of"):
        verify(copy(hop, dynamics="rk4"), go2())


def test_unknown_target_is_reported_not_checked(hop):
    report = verify(copy(hop, target_q=None), go2())
    assert report["not_checked"] == ["target_position", "target_rotation"] and np.isnan(report["target_position"])


def first_order(result):
    """The base re-integrated from its twists as quat1 does (p + R v h, rho + 1/2 rho (x) (0, omega h), normalised)."""
    h = result.times[1] - result.times[0]
    for k in range(len(result.times) - 1):
        pose = pin.XYZQUATToSE3(result.q[k, :7])
        twist = result.v[k + 1, :6] * h
        rho = pin.Quaternion(result.q[k, 6], *result.q[k, 3:6])
        turned = rho * pin.Quaternion(0.0, *(0.5 * twist[3:]))
        coeffs = rho.coeffs() + turned.coeffs()
        result.q[k + 1, :3] = pose.translation + pose.rotation @ twist[:3]
        result.q[k + 1, 3:7] = coeffs / np.linalg.norm(coeffs)
    return result


def test_first_order_integration_drift_is_a_figure_not_a_failure(synthetic_result):
    """The synthetic trot turns 1.2 rad and pitches: re-integrated to first order its base drifts from its own
    twists by millimetres; the drift is measured, with its own threshold, and no check fails on it."""
    robot = load_robot("go2")
    trot = consistent_velocities(copy(synthetic_result))  # v_{k+1} the velocity over [t_k, t_k+1], as lietraj's
    exact = verify(trot, robot)
    drifted = verify(first_order(copy(trot)), robot)
    assert exact["drift_position_m"] < 1e-9 and exact["drift_rotation_rad"] < 1e-9
    assert drifted["drift_position_m"] > 1e-3 and drifted["drift_rotation_rad"] > 1e-5
    assert exact["drift_within_threshold"] and not any(key.startswith("drift") for key in drifted["failed"])


def test_times_that_do_not_increase_and_non_finite_values_are_refused(hop):
    times = hop.times.copy()
    times[3] = times[2]
    with pytest.raises(ValueError, match="node times must increase"):
        verify(copy(hop, times=times), go2())
    broken = copy(hop)
    broken.v[4, 7] = np.nan
    with pytest.raises(ValueError, match="v has non-finite entries"):
        verify(broken, go2())


def test_a_trajectory_file_records_no_positions_to_compare(hop, tmp_path):
    """The trajectory layout (a planner's file from elsewhere) carries no contact positions: the check says
    "not checked" there, and the force check still reads every recorded force."""
    from lietraj.io import export_json, load_trajectory

    back = load_trajectory(export_json(hop, tmp_path / "hop.json"))
    report = verify(back, go2())
    assert np.isnan(report["position_mismatch"]) and "position_mismatch" in report["not_checked"]
    assert report["force_off_contact"] == 0.0 and report["passed"]


def test_creep_is_measured_from_each_touch_down():
    """A point that lands 0.5 m further for its second stance creeps only what it moves within each stance
    (here 0.3 mm in the first, 0.1 mm in the second); the other point never touches."""
    from lietraj.verify.nodes import _max_creep

    in_contact = np.array([[1, 0], [1, 0], [1, 0], [0, 0], [1, 0], [1, 0]], dtype=bool)
    positions = np.zeros((6, 2, 3))
    positions[:, 0, 0] = [0.0, 0.1e-3, 0.3e-3, 0.25, 0.5, 0.5]
    positions[:, 0, 1] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1e-3]
    positions[:, 1, 2] = 1.0  # in the air, far from anything: not a contact's creep
    assert _max_creep(positions, in_contact) == pytest.approx(0.3e-3, abs=1e-15)
    positions[2, 0, 0] = 0.0
    assert _max_creep(positions, in_contact) == pytest.approx(0.1e-3, abs=1e-15)
    assert _max_creep(positions, np.zeros_like(in_contact)) == 0.0


def test_the_report_gives_the_plans_largest_torque_and_force_rates(hop):
    """Figures, not checks: the largest joint torque change per second (N m/s, and in effort limits per second)
    and force component change per second between nodes (a lift-off's last force over its interval too; not
    a touch-down's first), from the verifier's own inverse dynamics, here within its 1e-2 N m of the stored torques."""
    report = verify(hop, go2())
    steps = np.diff(hop.times)[:, None]
    torque_rate = np.abs(np.diff(hop.tau, axis=0)) / steps
    assert report["torque_rate"] == pytest.approx(torque_rate.max(), abs=2 * TOLERANCES["torque_mismatch"] / steps.min())
    effort = go2().model.effortLimit[6:]
    assert report["torque_rate_share"] == pytest.approx((torque_rate / effort).max(), abs=2 * TOLERANCES["torque_mismatch"] / steps.min() / effort.min())
    contact = np.asarray(hop.in_contact, dtype=bool)
    forces = np.where(contact[..., None], hop.forces, 0.0)
    lift_off = contact[:-1] & ~contact[1:]
    assert lift_off.any()
    change = np.abs(np.diff(forces, axis=0)).max(axis=2)
    assert report["force_rate"] == pytest.approx((np.where(contact[:-1], change, 0.0) / steps).max(), rel=1e-12)
    assert report["force_rate"] > 0 and not {"torque_rate", "torque_rate_share", "force_rate"} & set(report["failed"])
