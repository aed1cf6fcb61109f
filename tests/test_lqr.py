"""The time-varying LQR controller (lietraj.sim.lqr): its Riccati recursion, its gains, a hop and a push it executes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from lietraj.sim import simulate
from lietraj.sim.lqr import LQRController, riccati_gains
from lietraj.sim.perturbation import Perturbation
from test_simulate import robot, standing_plan


def test_riccati_gains_reach_the_infinite_horizon_gain_far_from_the_end():
    """On a time-invariant unstable system, the first of 400 steps' gains is the discrete algebraic Riccati
    equation's gain, and the last is the one-step gain from P = Q."""
    rng = np.random.default_rng(3)
    A = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    Q, R = np.diag([1.0, 2.0, 3.0, 4.0]), np.diag([0.5, 2.0])
    gains = riccati_gains([(A, B)] * 400, Q, R)
    P = solve_discrete_are(A, B, Q, R)
    np.testing.assert_allclose(gains[0], np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-8)
    np.testing.assert_allclose(gains[-1], np.linalg.solve(R + B.T @ Q @ B, B.T @ Q @ A), rtol=1e-10)
    assert np.abs(np.linalg.eigvals(A - B @ gains[0])).max() < 1 < np.abs(np.linalg.eigvals(A)).max()


def test_a_go2_hop_executes_under_the_lqr(go2_hop):
    report = simulate(go2_hop, controller="lqr")
    assert report.executed, (report.failed, report.fall_reason)
    assert report.figures["contact_timing_s"] < 0.03 and report.figures["clipped_step_fraction"] < 0.05


@pytest.fixture(scope="module")
def resting_hop():
    """The conftest's Go2 hop, its feet leaving the ground at rest."""
    import lietraj
    from conftest import go2_hop_problem

    plan = lietraj.solve(go2_hop_problem().with_formulation(take_off="at_rest"))
    assert plan.converged and plan.verify["passed"], plan.message
    return plan


def test_the_default_controller_lands_the_lqr_on_the_balance_controller_on_a_plan_that_leaves_at_rest(resting_hop, go2_hop):
    """``auto``: a hop planned with take_off = at_rest runs under ``lqr-balance`` and executes; the free take-off's
    hop runs under the balance controller."""
    report = simulate(resting_hop)
    assert report.controller == "lqr-balance" and report.executed, (report.failed, report.fall_reason)
    assert report.summary()["controller"] == "lqr-balance"
    assert simulate(go2_hop).controller == "balance"


def test_auto_takes_the_tasks_own_controller_and_a_named_one_wins(resting_hop):
    """A plan whose task names its controller (``controller``, a flat-footed flip's lead: ``balance``) runs under it by
    default; a controller asked for by name wins."""
    import dataclasses

    from lietraj.sim.controllers import resolve_controller

    own = dataclasses.replace(resting_hop, options={**resting_hop.options, "controller": "balance"})
    assert resolve_controller("auto", resting_hop) == "lqr-balance"
    assert resolve_controller("auto", own) == "balance" and resolve_controller("lqr", own) == "lqr"


def test_the_handover_comes_at_the_sensed_touch_down_and_not_without_a_flight(resting_hop):
    """``lqr-balance`` senses the hop's touch-down within 30 ms of the plan's and hands over there; on a plan without
    a flight it runs the LQR throughout."""
    from lietraj.sim.controllers import LandingHandover

    controller = LandingHandover(resting_hop, robot("go2"))
    handed = []
    recording = lambda t, q, v, plan: (controller(t, q, v, plan), handed.append((t, controller.active is controller.landing)))[0]
    assert simulate(resting_hop, controller=recording).executed
    in_contact = resting_hop.in_contact.any(axis=1)
    landing = resting_hop.grid.hold_starts[int(np.flatnonzero(~in_contact)[-1]) + 1]
    assert abs(controller.touched_down - landing) < 0.03, (controller.touched_down, landing)
    first = next(t for t, balance in handed if balance)
    assert first == controller.touched_down
    assert all(balance for t, balance in handed if t >= first)
    standing = LandingHandover(standing_plan(), robot("go2"))
    assert simulate(standing_plan(), controller=standing, settle_s=0.2).executed
    assert standing.touched_down is None and standing.active is standing.flight


def test_the_handover_watches_the_first_landing_of_a_plan_with_two_flights(resting_hop):
    """With a second flight (the hop's schedule with its last stance's middle nodes off the ground), ``lqr-balance``
    watches from the middle of the first flight for the feet that land from it (on g1-stairs the LQR, run to the
    last landing, let a heel corner leave 64 ms before the second take-off)."""
    import dataclasses

    from lietraj.sim.controllers import LandingHandover

    in_contact = resting_hop.in_contact.copy()
    airborne = np.flatnonzero(~in_contact.any(axis=1))
    second = slice(airborne[-1] + 4, airborne[-1] + 6)
    in_contact[second] = False
    plan = dataclasses.replace(resting_hop, in_contact=in_contact)
    handover = LandingHandover(plan, robot("go2"), dt=5e-3, substeps=1)
    starts = plan.grid.hold_starts
    assert handover.watch_from == pytest.approx(0.5 * (starts[airborne[0]] + starts[airborne[-1] + 1]))
    assert len(handover.points) == 4


def test_the_lqr_brings_a_pushed_standing_robot_back():
    """The standing Go2 pushed sideways at 0.1 m/s at the start: the LQR brings it back within 5 mm and 0.005 rad of
    the plan; under the plan's torques alone it falls."""
    plan = standing_plan()
    q, v = plan.q[0].copy(), np.zeros(plan.v.shape[1])
    v[1] = 0.1
    controller = LQRController(plan, robot("go2"))
    report = simulate(plan, controller=controller, start=(q, v), settle_s=1.0)
    assert report.executed and report.figures["settled_position_m"] < 5e-3, report.figures
    assert report.figures["settled_rotation_rad"] < 5e-3, report.figures
    feed_forward = lambda t, q, v, plan: controller.tau[min(int(round((t - controller.t0) / controller.dt)), len(controller.tau) - 1)]
    assert simulate(plan, controller=feed_forward, start=(q, v), settle_s=1.0).fell


def test_the_lqr_states_its_joint_gains_and_runs_its_joint_damping_in_the_drives():
    controller = LQRController(standing_plan(), robot("go2"))
    kp, kd = controller.stated_gains()
    assert kp.shape == kd.shape == (12,) and np.all(kp > 0) and np.all(kd > 0)
    stiffness, damping = controller.gains_at(0.0)
    assert not np.any(stiffness) and np.array_equal(damping, kd)


def test_a_hop_leaving_at_rest_executes_on_a_state_2_and_3_ms_late(resting_hop):
    """The LQR's joint damping runs in the drives, on the joints' own encoders: with the torque held over each
    control period instead, 2 ms of sensing delay put a calf at 1.36 times its speed limit (3 ms: 2.29)."""
    for delay in (0.002, 0.003):
        report = simulate(resting_hop, perturbation=Perturbation(delay_s=delay))
        assert report.controller == "lqr-balance" and report.executed, (delay, report.failed, report.limit_reasons)


@pytest.mark.parametrize("options, message", [(dict(state_weights={"joints": 0.0}), "state weights must be positive"),
                                              (dict(state_weights={"knees": 1.0}), "state weights must be positive"),
                                              (dict(torque_weight=-1.0), "torque weight must be positive")])
def test_bad_weights_are_one_clear_error(options, message):
    with pytest.raises(ValueError, match=message):
        LQRController(standing_plan(), robot("go2"), **options)


def test_the_lqr_linearises_without_the_joint_limits(resting_hop):
    """A plan that holds a joint on its limit in the flight (the Go2 back-flip's front calves) gets the gains of the
    joint just inside it: MuJoCo's limit constraint, in the linearisation, made the LQR swing such a calf at 6 times
    its speed limit (on this hop, the gains' largest change was 2.5 against 0.025 without it)."""
    from dataclasses import replace

    go2 = robot("go2")
    flight = np.flatnonzero(~resting_hop.in_contact.any(axis=1))
    index = go2.model.joints[go2.model.getJointId("FL_calf_joint")].idx_q
    gains = []
    for offset in (0.0, 1e-3):
        q = resting_hop.q.copy()
        q[flight, index] = go2.model.upperPositionLimit[index] - offset
        controller = LQRController(replace(resting_hop, q=q), go2, beyond_s=0.1)
        gains.append(controller.gains[int(round((resting_hop.times[flight].mean() - controller.t0) / controller.dt))])
    assert np.abs(gains[0] - gains[1]).max() < 1e-2 * np.abs(gains[1]).max()


def test_a_sphere_on_the_margin_edge_is_linearised_as_touching():
    """The standing Go2 lifted by exactly the linearisation's contact margin: every foot sphere lies on the margin's
    edge, where the finite differences see its contact switch on and off. The margin is moved off the edge, and
    the transitions stay those of a robot on its feet (|A| of tens, not the 1e13 that broke the Riccati recursion
    at a Go2 front flip's touch-down)."""
    from dataclasses import replace

    from lietraj.sim.lqr import CONTACT_MARGIN

    plan = standing_plan()
    q = plan.q.copy()
    q[:, 2] += CONTACT_MARGIN
    controller = LQRController(replace(plan, q=q), robot("go2"), beyond_s=0.0)
    largest = max(np.abs(a).max() for a, _ in controller._transitions(4)[:20])
    assert largest < 1e3, largest
    assert np.all(np.isfinite(controller.gains)) and np.abs(controller.gains).max() < 1e4


def test_the_handover_waits_for_a_point_of_every_landing_foot(resting_hop):
    """Landed: each landing foot (a contact group) has a point down, not every point (a flat foot's corners do not
    land at once)."""
    from lietraj.sim.controllers import LandingHandover

    go2 = robot("go2")
    controller = LandingHandover(resting_hop, go2)
    assert len(controller.points) == 4 and all(len(group) == 1 for group in controller.points)
    q = resting_hop.q[int(np.flatnonzero(~resting_hop.in_contact.any(axis=1))[-1]) + 1]  # the landing node: all down
    assert controller._landed(q)
    foot, base = controller.points[0][0], go2.frame_id("base")
    controller.points = [[foot, base]]  # one foot, a corner down and one up
    assert controller._landed(q)
    controller.points = [[foot], [base]]  # two feet, one of them up
    assert not controller._landed(q)
