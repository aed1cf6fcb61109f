"""The balance controller (lietraj/sim/balance.py): its solver, the plan's base and forces as a reference, a
standing humanoid, a push, and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize

import lietraj
from lietraj import Phase, build_problem
from lietraj.cli import main
from lietraj.io import save_result
from lietraj.sim import simulate
from lietraj.sim import balance
from lietraj.sim.balance import BALANCE_FREQUENCY_HZ, PENDULUM_HEIGHT_M, BalanceController, default_frequency, least_squares, support_joints
from lietraj.sim.control import PlanReference
from test_simulate import one_line_error, robot, standing_plan


def test_least_squares_is_the_constrained_optimum():
    """Equalities, inequalities and a cost: the null-space and least-distance solution is a general solver's."""
    rng = np.random.default_rng(3)
    cost, target = rng.normal(size=(15, 12)), rng.normal(size=15)
    equality, value = rng.normal(size=(4, 12)), rng.normal(size=4)
    inequality, bound = rng.normal(size=(8, 12)), rng.normal(size=8) + 1.0
    x = least_squares(cost, target, equality, value, inequality, bound)
    np.testing.assert_allclose(equality @ x, value, atol=1e-10)
    assert np.min(inequality @ x - bound) > -1e-9 and np.min(inequality @ x - bound) < 1e-9  # some bound is active
    general = minimize(lambda y: np.sum((cost @ y - target) ** 2), np.zeros(12), jac=lambda y: 2 * cost.T @ (cost @ y - target),
                       method="SLSQP", options={"ftol": 1e-12, "maxiter": 500},
                       constraints=[{"type": "eq", "fun": lambda y: equality @ y - value, "jac": lambda y: equality},
                                    {"type": "ineq", "fun": lambda y: inequality @ y - bound, "jac": lambda y: inequality}])
    np.testing.assert_allclose(x, general.x, atol=1e-6)
    assert least_squares(cost, target, equality, value, np.vstack([np.eye(1, 12), -np.eye(1, 12)]), np.array([1.0, 0.0])) is None


def test_reference_base_and_forces_pass_through_the_nodes(go2_hop):
    """The base over each hold (M_{k-1} exp((h/2 + e) v_k + e^2/2 a_k)): at node times within O(h^2) of the plan's,
    continuous at the holds' ends (to the plan's own integration residual); the forces and the schedule are node k's over its hold."""
    reference = PlanReference(go2_hop)
    h = go2_hop.times[1] - go2_hop.times[0]
    bound = h**2 * np.abs(go2_hop.a[:, :6]).max() / 8 + 1e-9
    for k, t in enumerate(go2_hop.times[1:-1], start=1):
        placement, velocity = reference.base(t)
        error = pin.log6(pin.XYZQUATToSE3(go2_hop.q[k, :7]).actInv(placement)).vector
        assert np.linalg.norm(error) < 3 * bound
        np.testing.assert_allclose(velocity, go2_hop.v[k, :6] + 0.5 * h * go2_hop.a[k, :6], atol=1e-12)
        before, after = reference.base(t + 0.5 * h - 1e-9)[0], reference.base(t + 0.5 * h + 1e-9)[0]
        assert np.linalg.norm(pin.log6(before.actInv(after)).vector) < 1e-4  # the plan integrates its base within tolerance
        schedule, forces = reference.contacts(t)
        np.testing.assert_array_equal(schedule, go2_hop.in_contact[k])
        np.testing.assert_allclose(forces, go2_hop.forces[k])
    assert not np.any(reference.base(go2_hop.times[-1] + 1.0)[1])  # past the end: the last node, at rest


def test_the_support_joints_are_the_chains_to_the_held_points():
    """Talos's feet are held through its legs only; its hands add the torso and the arms, not the head."""
    talos = robot("talos")
    model = talos.model
    names = lambda mask: {model.names[int(j) + 2] for j in np.flatnonzero(mask)}
    points = lambda kind: [talos.frame_id(n) for group, names in talos.contact_groups.items() if kind in group for n in names]
    feet = points("foot")
    assert names(support_joints(model, feet)) == {f"leg_{side}_{i}_joint" for side in ("left", "right") for i in range(1, 7)}
    with_hands = names(support_joints(model, feet + points("hand")))
    assert {"torso_1_joint", "torso_2_joint", "arm_left_1_joint", "arm_right_4_joint"} <= with_hands
    assert not any(n.startswith("head") for n in with_hands)
    assert not support_joints(model, []).any()


def talos_standing(duration: float, **options) -> lietraj.Result:
    """Talos standing on both feet for ``duration`` s: its gravity-compensation plan (``options`` to solve)."""
    talos = robot("talos")
    feet = tuple(g for g in talos.contact_groups if "foot" in g)
    return lietraj.solve(build_problem(talos, "se3", [Phase(feet, duration)], h=0.05, name="stand"), **options)


def test_every_joint_is_held_to_its_torque_limit_in_stance_and_in_flight():
    """Every joint's torque limit is a row, not only the support joints': in flight (a clipped arm is whipped
    about by the legs: docs/simulation.md) and in stance where it can hold (a clipped stance wrist is dragged past
    its speed limit by the torso: the walk's)."""
    talos = robot("talos")
    plan = talos_standing(0.2, verify=False)
    flight = dataclasses.replace(plan, in_contact=np.zeros_like(plan.in_contact), forces=np.zeros_like(plan.forces))
    q, v = plan.q[2].copy(), plan.v[2].copy()
    arms = np.array([talos.model.names[j].startswith("arm") for j in range(2, talos.model.njoints)])
    v[6:][arms] += 1.0  # every arm joint 1 rad/s off its plan (within its speed limit): the PD asks beyond the wrists' torques
    effort = talos.model.effortLimit[6:]
    for schedule in (plan, flight):
        assert np.all(np.abs(BalanceController(schedule, talos)(0.1, q, v, schedule)) <= effort * (1 + 1e-6))


def test_a_standing_humanoid_stays_put():
    """Talos under its gravity-compensation plan (0.5 s, then 0.5 s holding it): in place to the soft contacts' sink."""
    plan = talos_standing(0.5)
    assert plan.converged, plan.message
    report = simulate(plan, controller="balance")
    assert report.executed, report.failed
    assert report.figures["settled_position_m"] < 3e-3 and report.figures["settled_rotation_rad"] < 3e-3
    assert report.figures["unplanned_contact_events"] == 0 and report.figures["clipped_step_fraction"] == 0.0


def test_a_taller_robot_gets_a_slower_pd():
    """The default bandwidth: 5 Hz on the Go2 (its centre of mass below 0.3 m), sqrt(0.3 / h) of it on a standing
    Talos (h about 0.9 m), and the stated gains are that bandwidth's."""
    go2, talos = standing_plan(), talos_standing(0.2, verify=False)
    assert default_frequency(go2, robot("go2")) == BALANCE_FREQUENCY_HZ
    model = robot("talos").model
    height = pin.centerOfMass(model, model.createData(), talos.q[0])[2]
    assert 0.8 < height < 1.0
    frequency = default_frequency(talos, robot("talos"))
    assert frequency == pytest.approx(BALANCE_FREQUENCY_HZ * np.sqrt(PENDULUM_HEIGHT_M / height), rel=1e-12)
    kp, kd = BalanceController(talos, robot("talos")).stated_gains()
    np.testing.assert_allclose(kp, (2 * np.pi * frequency) ** 2)
    np.testing.assert_allclose(kd, 2 * 2 * np.pi * frequency)


def test_a_flat_foot_s_corners_have_a_lower_least_force():
    """The least normal force's share: 0.1 on each corner of Talos's flat feet, 0.3 on its hands' points and on the
    Go2's point feet."""
    talos = talos_standing(0.2, verify=False)
    shares = dict(zip(talos.contact_names, BalanceController(talos, robot("talos")).least_force))
    assert {shares[name] for name in shares if "foot" in name} == {balance.FLAT_FOOT_LEAST_FORCE}
    assert {shares[name] for name in shares if "hand" in name} == {balance.LEAST_FORCE}
    assert set(BalanceController(standing_plan(), robot("go2")).least_force) == {balance.LEAST_FORCE}


def test_a_pushed_go2_recovers():
    """Go2 standing, its base pushed at 0.6 m/s at the start: back within a centimetre, no foot lifted (measured
    6.4 mm; joint tracking 11.9 mm, with four corner touches)."""
    plan = standing_plan()
    q, v = plan.q[0].copy(), plan.v[0].copy()
    v[0] += 0.6
    report = simulate(plan, controller="balance", settle_s=1.5, start=(q, v))
    assert report.executed and report.figures["max_position_m"] > 0.02  # it was pushed
    assert report.figures["settled_position_m"] < 0.01 and report.figures["unplanned_contact_events"] == 0


def test_both_controllers_run_the_hop_from_the_command_line(go2_hop, tmp_path, capsys):
    path = save_result(go2_hop, tmp_path / "hop.npz")
    for controller in ("track", "balance"):
        assert main(["simulate", str(path), "--controller", controller]) == 0
        out = capsys.readouterr().out.strip().splitlines()
        assert f"{controller} controller" in out[0] and out[-1] == "simulate -> executed"


@pytest.mark.parametrize("options, message", [({"frequency_hz": 0.0}, "must be positive"),
                                              ({"weights": {"base": -1.0}}, "weights must be positive"),
                                              ({"weights": {"speed": 1.0}}, "weights must be positive"),
                                              ({"least_force": 1.0}, "least force shares"),
                                              ({"flat_foot_least_force": -0.1}, "least force shares")])
def test_bad_balance_options_are_refused(go2_hop, options, message):
    with pytest.raises(ValueError, match=message):
        BalanceController(go2_hop, robot("go2"), **options)


def test_a_start_of_the_wrong_shape_is_refused(go2_hop):
    with pytest.raises(ValueError, match="start must be"):
        simulate(go2_hop, start=(go2_hop.q[0][:7], go2_hop.v[0]))


def test_bad_balance_gains_are_one_line_and_exit_2(go2_hop, tmp_path, capsys):
    path = save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["simulate", str(path), "--controller", "balance", "--damping", "0"]) == 2
    assert "must be positive" in one_line_error(capsys)


def test_the_joints_are_held_to_their_speed_limits():
    """A joint at its velocity limit with its plan far ahead: the PD would carry it past (main's controller did);
    the speed rows keep v_j + a_j T within the limit, a = the free-floating dynamics' under the torques."""
    talos = robot("talos")
    plan = talos_standing(0.2, verify=False)
    flight = dataclasses.replace(plan, in_contact=np.zeros_like(plan.in_contact), forces=np.zeros_like(plan.forces))
    model = talos.model
    knees = np.array([model.names[j] in ("leg_left_4_joint", "leg_right_4_joint") for j in range(2, model.njoints)])
    q, v = plan.q[2].copy(), plan.v[2].copy()
    limit = model.velocityLimit[6:]
    v[6:][knees] = limit[knees]
    q[7:][knees] -= 0.5  # the plan 0.5 rad ahead: the PD accelerates the knees on
    tau = BalanceController(flight, talos)(0.1, q, v, flight)
    a = pin.aba(model, model.createData(), q, v, np.r_[np.zeros(6), tau])
    speed = v[6:] + a[6:] * balance.SPEED_HORIZON_S
    assert np.all(np.abs(speed[knees]) <= limit[knees] * (1 + 1e-6))
