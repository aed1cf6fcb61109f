"""Simulation in MuJoCo: the model equals Pinocchio's, a standing plan stays put, a hop executes, bad input."""

from __future__ import annotations

import dataclasses
import json
import functools
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import lietraj
from lietraj import Phase, Target, build_problem, load_robot
from lietraj.cli import main
from lietraj.io import save_result
from lietraj.sim import build_model, simulate
from lietraj.robots import with_joint_limits
from lietraj.sim import balance
from lietraj.sim.control import PlanReference
from lietraj.sim.controllers import make_controller
from lietraj.sim.run import _speed_figures, _unplanned_touches
from lietraj.links import LINK_RADIUS
from lietraj.sim.model import CONTACT_RADIUS, HFIELD_MARGIN, _add_ground, to_mujoco, to_pinocchio
from lietraj.tasks import load_problem
from lietraj.terrain import Block, HeightMap, Terrain
from test_own_robot import solo_task


@functools.cache
def robot(name: str):
    return load_robot(name)


def random_state(model: pin.Model, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = pin.randomConfiguration(model, np.r_[-np.ones(7), model.lowerPositionLimit[7:]], np.r_[np.ones(7), model.upperPositionLimit[7:]])
    return q, rng.normal(size=model.nv)


def check_model_equals_pinocchio(rob: lietraj.Robot) -> None:
    """Tree, masses, inertias, axes, limits and joint order; then M(q), gravity and kinematics at a random state."""
    model = rob.model
    sim = build_model(rob)
    m = sim.model
    assert [m.joint(i).name for i in range(m.njnt)] == list(model.names[1:])
    assert [m.body(i).name for i in range(1, m.nbody)] == list(model.names[1:])
    assert m.nq == model.nq and m.nv == model.nv and m.nu == model.nv - 6
    for j in range(1, model.njoints):
        body, inertia = m.body(j), model.inertias[j]
        assert m.body_parentid[j] == model.parents[j]
        assert body.mass[0] == pytest.approx(inertia.mass, rel=1e-12)
        np.testing.assert_allclose(body.ipos, inertia.lever, atol=1e-9)
        principal = pin.Quaternion(*body.iquat).matrix()
        np.testing.assert_allclose(principal @ np.diag(body.inertia) @ principal.T, inertia.inertia, atol=1e-9)
    np.testing.assert_allclose(m.jnt_range[1:], np.stack([model.lowerPositionLimit[7:], model.upperPositionLimit[7:]], axis=1))
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], model.effortLimit[6:])
    np.testing.assert_array_equal(m.actuator_trnid[:, 0], np.arange(1, m.njnt))

    q, v = random_state(model)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = to_mujoco(q, v)
    mujoco.mj_forward(m, d)
    pin.forwardKinematics(model, pin_data := model.createData(), q, v)
    for j in range(1, model.njoints):
        np.testing.assert_allclose(d.xpos[j], pin_data.oMi[j].translation, atol=1e-9)
        velocity = np.zeros(6)  # MuJoCo: angular then linear, here in the body frame
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, j, velocity, 1)
        np.testing.assert_allclose(velocity, np.r_[pin_data.v[j].angular, pin_data.v[j].linear], atol=1e-8)
    # the kinetic energy's metric and gravity, with MuJoCo's base velocity in the world frame: v_mj = T v_pin
    transform = np.eye(model.nv)
    transform[:3, :3] = pin.XYZQUATToSE3(q[:7]).rotation
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    np.testing.assert_allclose(transform.T @ full @ transform, pin.crba(model, pin_data, q), atol=1e-8)
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(transform.T @ d.qfrc_bias, pin.rnea(model, pin_data, q, np.zeros(model.nv), np.zeros(model.nv)), atol=1e-8)
    np.testing.assert_allclose(to_pinocchio(*to_mujoco(q, v))[1], v, atol=1e-12)


@pytest.mark.parametrize("name", ["talos", "g1", "go2"])
def test_model_equals_pinocchio_for_the_study_robots(name):
    check_model_equals_pinocchio(robot(name))


def test_model_equals_pinocchio_for_a_robot_from_a_task_file(tmp_path):
    check_model_equals_pinocchio(load_problem(solo_task(tmp_path)).robot)


def test_contact_spheres_rest_on_their_points():
    """At the stance, each sphere's lowest point is its contact point, on the ground."""
    rob = robot("g1")
    sim = build_model(rob)
    d = mujoco.MjData(sim.model)
    d.qpos[:] = to_mujoco(rob.stance_q, np.zeros(rob.model.nv))[0]
    mujoco.mj_kinematics(sim.model, d)
    data = rob.model.createData()
    pin.framesForwardKinematics(rob.model, data, rob.stance_q)
    feet = [p for p in rob.contact_points if "foot" in p]
    for name in feet:
        lowest = d.geom_xpos[sim.contact_geoms[rob.contact_points.index(name)]] - [0, 0, CONTACT_RADIUS]
        np.testing.assert_allclose(lowest, data.oMf[rob.frame_id(name)].translation, atol=1e-9)
        assert abs(lowest[2]) < 1e-9


def test_blocks_and_pits_become_the_ground_the_plan_had():
    """A ray from above hits the MuJoCo ground at the terrain's height, away from the blended edges."""
    terrain = Terrain([Block((1.0, 0.0), (0.6, 1.0), 0.3, friction=0.5), Block((-1.0, 0.5), (0.4, 0.4), -0.5)], friction=0.8)
    sim = build_model(robot("go2"), terrain)
    d = mujoco.MjData(sim.model)
    d.qpos[2] = 100.0  # the robot out of the rays' way
    mujoco.mj_forward(sim.model, d)
    rng = np.random.default_rng(1)
    points = np.vstack([rng.uniform(-2, 2, size=(40, 2)), [[1.0, 0.0], [-1.0, 0.5], [0.0, 0.0]]])
    geom, checked = np.zeros(1, dtype=np.int32), 0
    for xy in points:
        near_edge = any(np.any(np.abs(xy[a] - b.bounds[a]) < 0.03) for b in terrain.blocks for a in range(2))
        if near_edge:
            continue
        distance = mujoco.mj_ray(sim.model, d, np.r_[xy, 5.0], np.array([0, 0, -1.0]), None, 1, -1, geom)
        assert 5.0 - distance == pytest.approx(terrain.height(xy)[0][0], abs=1e-9)
        assert sim.model.geom_friction[geom[0], 0] == pytest.approx(terrain.friction_at(xy)[0][0])
        checked += 1
    assert checked > 30
    robot_geoms = np.r_[sim.contact_geoms, sim.link_geoms]  # the ground's friction is the one a contact takes
    assert np.all(sim.model.geom_priority[sim.ground_geoms] > sim.model.geom_priority[robot_geoms].max())


@pytest.mark.parametrize("name", ["g1", "talos", "go2"])
def test_no_capsule_inside_a_foot(name):
    """Every segment of 1 mm or more gets a capsule but the G1's ankles' (pitch to roll joint, 3 cm above the sole at
    the stance): each capsule built clears the soles by a capsule radius or more there."""
    sim, model = build_model(robot(name)), robot(name).model
    data = mujoco.MjData(sim.model)
    data.qpos[:] = to_mujoco(robot(name).stance_q, np.zeros(model.nv))[0]
    mujoco.mj_kinematics(sim.model, data)
    lowest = [data.geom_xpos[g][2] - abs(sim.model.geom_size[g][1] * data.geom_xmat[g][8]) for g in sim.link_geoms]
    assert min(lowest) - LINK_RADIUS >= LINK_RADIUS - 1e-9
    built = {sim.model.geom(g).name[5:] for g in sim.link_geoms}
    segments = {model.names[j] for j in range(2, model.njoints) if np.linalg.norm(model.jointPlacements[j].translation) > 1e-3}
    assert segments - built == ({"left_ankle_roll_joint", "right_ankle_roll_joint"} if name == "g1" else set())


def test_touching_blocks_share_one_edge():
    """Two stairs whose common edge is 0.425 + 0.175 and 1.35 - 0.75 (0.6 a rounding apart) build, each at its height."""
    terrain = Terrain([Block((0.425, 0.0), (0.35, 2.0), 0.15), Block((1.35, 0.0), (1.5, 2.0), 0.3)])
    assert terrain.blocks[0].bounds[0, 1] != terrain.blocks[1].bounds[0, 0]
    sim = build_model(robot("g1"), terrain)
    for x, height in ((0.4, 0.15), (0.599, 0.15), (0.601, 0.3), (1.0, 0.3)):
        assert ground_height(sim, np.array([x, 0.0]))[0] == pytest.approx(height, abs=1e-9)


def hilly(friction: float = 0.7) -> Terrain:
    """A non-square, asymmetric map over [-1.2, 1.2] x [-0.9, 0.9]: hills of 8 cm on a 7 cm rise, slopes up to 0.43."""
    i, j = np.meshgrid(np.arange(13), np.arange(10), indexing="ij")
    return Terrain(height_map=HeightMap(0.08 * np.sin(0.9 * i) * np.cos(0.7 * j) + 0.006 * i, (-1.2, -0.9), 0.2), friction=friction)


def ground_height(sim, xy: np.ndarray) -> tuple[float, int]:
    """Where a ray down from z = 5 hits the MuJoCo ground at xy (-inf: nothing), and the geom it hits."""
    d = mujoco.MjData(sim.model)
    d.qpos[2] = 100.0  # the robot out of the ray's way
    mujoco.mj_kinematics(sim.model, d)
    geom = np.zeros(1, dtype=np.int32)
    distance = mujoco.mj_ray(sim.model, d, np.r_[xy, 5.0], np.array([0, 0, -1.0]), None, 1, -1, geom)
    return (5.0 - distance if distance >= 0 else -np.inf), int(geom[0])


def test_a_height_map_becomes_a_heightfield_at_the_plans_height():
    """Rays hit the heightfield at Terrain.height within 1 mm (the triangles against the spline; 0.2 mm measured),
    over the grid and the margin beyond it, where the border's height holds; no ground beyond the margin."""
    terrain = hilly()
    sim = build_model(robot("go2"), terrain)
    (hfield,) = sim.ground_geoms
    assert sim.model.geom_type[hfield] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert sim.model.geom_friction[hfield, 0] == pytest.approx(0.7)
    assert sim.model.geom_priority[hfield] > sim.model.geom_priority[np.r_[sim.contact_geoms, sim.link_geoms]].max()
    bounds = terrain.height_map.bounds
    points = np.random.default_rng(2).uniform(bounds[:, 0] - 0.9 * HFIELD_MARGIN, bounds[:, 1] + 0.9 * HFIELD_MARGIN, size=(300, 2))
    assert terrain.outside_map(points).sum() > 100
    hits = np.array([ground_height(sim, xy) for xy in points])
    assert np.all(hits[:, 1] == hfield)
    np.testing.assert_allclose(hits[:, 0], terrain.height(points)[0], atol=1e-3)
    assert ground_height(sim, bounds[:, 1] + 1.1 * HFIELD_MARGIN)[0] == -np.inf


def test_a_ball_rests_on_the_height_map_at_the_plans_height():
    """Contact spheres dropped along z onto the hills at random points rest, touching the plan's surface (centre
    at h + r sqrt(1 + |grad h|^2)) within 1 mm, MuJoCo's soft-contact sink included."""
    terrain = hilly()
    bounds = terrain.height_map.bounds
    points = np.random.default_rng(3).uniform(bounds[:, 0], bounds[:, 1], size=(12, 2))
    h, gradient, _ = terrain.height(points)
    spec = mujoco.MjSpec()
    _add_ground(spec, terrain)
    for xy, z in zip(points, h):
        ball = spec.worldbody.add_body(pos=[*xy, z + 0.03])
        ball.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], damping=1.0)
        ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[CONTACT_RADIUS, 0, 0], mass=0.1, contype=1, conaffinity=0)
    model = spec.compile()
    d = mujoco.MjData(model)
    mujoco.mj_step(model, d, 1000)
    settled = d.qpos.copy()
    mujoco.mj_step(model, d, 250)
    # at rest by physical measures, not bit-level ones (MuJoCo releases differ in their solver's last digits):
    # over the next 0.5 s no ball moves 10 um, and none moves at 0.1 mm/s
    assert np.abs(d.qpos - settled).max() < 1e-5
    assert np.abs(d.qvel).max() < 1e-4
    centre = h + 0.03 + d.qpos
    np.testing.assert_allclose(centre, h + CONTACT_RADIUS * np.sqrt(1 + np.sum(gradient**2, axis=1)), atol=1e-3)


@functools.cache
def unequal_hop() -> lietraj.Result:
    """The Go2 hop of tests/conftest.py with coarse stances (0.04 s steps) and a fine flight (0.01 s): the mean
    step, 0.0215 s, puts node 9 (in flight) where the take-off's node 5 is. Solved to Ipopt's optimum, as the
    go2_hop fixture: the reference's bounds below take the integration rows as held (1e-8), not to 1e-4."""
    feet = tuple(robot("go2").contact_groups)
    phases = [Phase(feet, 0.2, h=0.04), Phase((), 0.16, h=0.01), Phase(feet, 0.2, h=0.04)]
    result = lietraj.solve(build_problem(robot("go2"), "se3", phases, h=0.02, target=Target((0.1, 0.0, 0.0)), name="hop-unequal"),
                           stop="converged")
    assert result.converged and result.verify["passed"], result.message
    assert set(np.round(np.diff(result.times), 9)) == {0.01, 0.04}
    return result


@pytest.fixture(params=["equal", "unequal"])
def hop_plan(request) -> lietraj.Result:
    return request.getfixturevalue("go2_hop") if request.param == "equal" else unequal_hop()


def test_reference_passes_through_the_nodes(hop_plan):
    """The centred-hold reference on the plan's own steps: node k over t_k - h_{k-1}/2 .. t_k + h_k/2, at the
    node times within h_{k-1}^2 |a_k| / 8 of the plan's joints; its velocity continuous, its position too where
    the steps are equal, and where they change it steps by H_k a_k (h_k - h_{k-1}) / 4 (H_k the hold)."""
    plan = hop_plan
    reference, steps = PlanReference(plan), np.diff(plan.times)
    for k, t in enumerate(plan.times[1:-1], start=1):
        before_step, step = steps[k - 1], steps[k]
        hold_start, hold_end = t - 0.5 * before_step, t + 0.5 * step
        assert [reference.node(t), reference.node(hold_start + 1e-9), reference.node(hold_start - 1e-9)] == [k, k, k - 1]
        position, rate, tau = reference(t)
        np.testing.assert_allclose(position, plan.q[k, 7:], atol=before_step**2 * np.abs(plan.a[k, 6:]).max() / 8 + 1e-9)
        np.testing.assert_allclose(tau, plan.tau[k])
        before, after = reference(hold_end - 1e-9), reference(hold_end + 1e-9)
        jump = 0.5 * (before_step + step) * (step - before_step) / 4 * plan.a[k, 6:]
        np.testing.assert_allclose(after[0] - before[0], jump, atol=1e-6)
        np.testing.assert_allclose(before[1], after[1], atol=1e-5 * max(1.0, np.abs(plan.a).max()))
        np.testing.assert_allclose(after[1], plan.v[k + 1, 6:], atol=1e-6)  # the next hold starts at v_{k+1}


def test_a_hop_with_a_fine_flight_and_coarse_stances_executes():
    """The unequal-step hop, under the default controller: executed, each foot leaving where the take-off node's
    hold starts (0.2 - 0.04 / 2 s) and landing where the touch-down node's does (0.36 - 0.01 / 2 s). On the mean
    step (before the plan's clock) it fell at 0.347 s, its contact timing 0.098 s off."""
    report = simulate(unequal_hop())
    assert report.executed, (report.failed, report.fall_reason)
    assert report.figures["contact_timing_s"] < 0.02
    for events in report.events.values():
        assert [kind for kind, _ in events["planned"]] == ["take-off", "touch-down"]
        np.testing.assert_allclose([t for _, t in events["planned"]], [0.18, 0.355], atol=1e-9)


def test_a_joint_speed_is_judged_over_10_ms_against_its_limit():
    """Limit 10 rad/s: 11.9 rad/s held passes, 12.1 held fails (1.2 times the limit); a 1 ms spike to 50 rad/s
    amid 5 rad/s averages 9.5 over its 10 ms and passes; a joint with no limit is not held to one."""
    times, dt = 1e-3 * np.arange(1, 101), 1e-3
    limits = np.array([10.0, np.inf])
    held, spike = np.full((100, 2), 11.9), np.full((100, 2), 5.0)
    spike[50, 0] = -50.0
    assert _speed_figures(held, limits, ["knee", "free"], times, dt) == (pytest.approx(1.19), 0.0, None)
    assert _speed_figures(spike, limits, ["knee", "free"], times, dt)[:2] == (pytest.approx(0.95), 0.0)
    held[40:60, 0] = -12.1
    ratio, excess, why = _speed_figures(held, limits, ["knee", "free"], times, dt)
    assert ratio == pytest.approx(1.21) and excess == pytest.approx(0.1)
    assert why == "knee at 12.1 rad/s over the 10 ms to 0.050 s, 1.21 times its limit 10 rad/s"


def test_a_hop_beyond_its_joints_velocity_limits_is_not_executed(go2_hop):
    """The hop on a Go2 whose calves' velocity limit is 1 rad/s: it hops as before, but not within its limits."""
    slow = with_joint_limits(robot("go2"), {"*_calf_joint": {"velocity": 1.0}})
    report = simulate(go2_hop, robot=slow)
    assert report.failed == ["joint_speed_ratio"] and report.figures["joint_speed_ratio"] > 1.2
    assert report.figures["joint_speed_excess_rad_s"] == pytest.approx(report.figures["joint_speed_ratio"] * 1.0 - 1.2)  # the calves lead both
    assert len(report.limit_reasons) == 1 and "_calf_joint at " in report.limit_reasons[0]
    assert simulate(go2_hop).figures["joint_speed_ratio"] < 1.2


def test_a_foot_on_the_ground_where_the_plan_has_it_in_the_air_is_not_executed():
    """The standing Go2's plan with one foot in the air (no force on it): the robot stands as before on four feet,
    which is a touch the plan does not have."""
    plan = standing_plan()
    in_contact = plan.in_contact.copy()
    in_contact[:, 0] = False
    forces = plan.forces.copy()
    forces[:, 0] = 0.0
    report = simulate(dataclasses.replace(plan, in_contact=in_contact, forces=forces))
    assert "unplanned_touch_s" in report.failed and report.figures["unplanned_touch_s"] > 0.5
    assert report.limit_reasons[-1].startswith(f"{plan.contact_names[0]} touched the ground at ")
    assert simulate(plan).figures["unplanned_touch_s"] == 0.0


def test_the_balance_controller_gives_torques_where_not_even_its_friction_cones_hold(monkeypatch):
    """Where neither the torque limits with the speed limits, the torque limits alone nor the friction cones with
    their least forces can hold (the Solo-12 back-flip fallen on its back, 2.2 s into its simulation), the
    controller solves its costs alone, having dropped the rows in that order (a Go2's joints are all support joints)."""
    plan = standing_plan()
    controller = balance.BalanceController(plan, robot("go2"))
    solved = balance.least_squares
    calls = []
    monkeypatch.setattr(balance, "least_squares", lambda *rows: calls.append(len(rows[-1])) or (solved(*rows) if len(calls) == 4 else None))
    tau = controller(0.1, plan.q[2], plan.v[2], plan)
    assert calls[3] == 0 and calls[0] > calls[1] > calls[2] > calls[3] and np.all(np.isfinite(tau)) and tau.shape == (12,)


def test_unplanned_touches_allow_the_timing_tolerance():
    """A foot planned down from 0.2 s touching from 0.16 s: within the 0.05 s tolerance; from 0.14 s: 10 ms too early."""
    times, dt = 1e-3 * np.arange(1, 301), 1e-3
    planned = (times >= 0.2)[:, None]
    assert _unplanned_touches((times >= 0.16)[:, None], planned, ("foot",), times, dt) == (0.0, None)
    seconds, why = _unplanned_touches((times >= 0.14)[:, None], planned, ("foot",), times, dt)
    assert seconds == pytest.approx(0.01, abs=1.5e-3) and why == "foot touched the ground at 0.140 s, where the plan has it in the air"


@functools.cache
def standing_plan() -> lietraj.Result:
    """Go2 stands still for 0.5 s: a zero-displacement problem, so the torques are the plan's gravity compensation
    (Ipopt's optimum, 5 iterations: its first verified iterate, at 2, leans the front calves' LQR stiffness to -0.5)."""
    feet = tuple(robot("go2").contact_groups)
    result = lietraj.solve(build_problem(robot("go2"), "se3", [Phase(feet, 0.5)], h=0.05, name="stand"), stop="converged")
    assert result.converged, result.message
    return result


def test_a_standing_robot_stays_put():
    report = lietraj.simulate(standing_plan(), settle_s=1.5)
    assert report.executed and not report.fell, report.failed
    assert report.figures["settled_position_m"] < 5e-3  # the soft contacts' sink
    assert report.figures["settled_rotation_rad"] < 5e-3
    assert report.figures["unplanned_contact_events"] == 0 and report.figures["clipped_step_fraction"] == 0.0


def test_without_torques_it_falls():
    """A controller that applies nothing: the robot collapses, and the verdict says so."""
    plan = standing_plan()
    zero = lambda t, q, v, plan: np.zeros(q.size - 7)
    report = simulate(plan, controller=zero)
    assert report.fell and not report.executed and "fell" in report.failed
    assert report.gains is None


def test_a_small_go2_hop_executes(go2_hop, tmp_path, capsys):
    path = tmp_path / "hop.npz"
    save_result(go2_hop, path)
    assert main(["simulate", str(path), "--png", str(tmp_path / "sim.png")]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == "simulate -> executed"
    assert (tmp_path / "sim.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = simulate(go2_hop)
    assert report.figures["final_position_m"] < 0.05 and report.figures["contact_timing_s"] < 0.05
    for events in report.events.values():  # each foot leaves and lands when planned, within the timing bound
        assert [kind for kind, _ in events["planned"]] == ["take-off", "touch-down"]
        for (kind, planned), (kind_simulated, simulated) in zip(events["planned"], events["simulated"]):
            assert kind_simulated == kind and abs(simulated - planned) < 0.05


def test_a_plan_whose_base_does_not_follow_from_its_torques_is_not_executed(go2_hop, tmp_path, capsys):
    """The hop's base moved 0.3 m further from take-off on, joints and torques kept: the robot lands where its
    torques take it, 0.3 m short of that plan's end; exit 5 (not executed, as in solve --simulate), naming the final position."""
    path = tmp_path / "farther.npz"
    save_result(_farther(go2_hop), path)
    assert main(["simulate", str(path)]) == 5
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("simulate -> NOT executed: ") and "final_position_m" in last


def test_a_hop_of_a_robot_from_a_task_file_executes(tmp_path, capsys):
    """Solo-12 through a task file's [robot] table hops 5 cm; the result file alone rebuilds it for MuJoCo."""
    result = lietraj.solve(load_problem(solo_task(tmp_path, durations=(0.1, 0.1, 0.1), h=0.02, dx=0.05)))
    assert result.converged, result.message
    path = save_result(result, tmp_path / "solo.npz")
    assert main(["simulate", str(path)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "simulate -> executed"


def test_standing_on_a_block_needs_the_block():
    """Go2 stands on a 0.1 m block: executed on the result's terrain; with the terrain dropped, tracking its joints
    it lands 0.1 m lower (the balance controller would stretch its legs back up to the plan's base height)."""
    go2 = robot("go2")
    start = go2.stance_q.copy()
    start[2] += 0.1
    terrain = Terrain([Block((0.0, 0.0), (1.0, 1.0), 0.1, friction=0.6)])
    problem = build_problem(go2, "se3", [Phase(tuple(go2.contact_groups), 0.3)], h=0.05, name="on-a-block", start_q=start,
                            terrain=terrain)
    result = lietraj.solve(problem)
    assert result.converged, result.message
    assert simulate(result).executed
    report = simulate(dataclasses.replace(result, terrain=None), controller="track")
    assert report.failed == ["final_position_m"] and report.figures["final_position_m"] == pytest.approx(0.1, abs=0.01)


def test_standing_on_a_sloped_height_map_needs_the_map():
    """Go2 stands on a 10 degree slope 0.2 m up, a height map: executed on it (settled within 5 mm); with the
    terrain dropped, tracking its joints it ends more than 0.1 m away."""
    go2, slope = robot("go2"), np.tan(np.radians(10.0))
    grid = np.arange(9) * 0.25 - 1.0
    terrain = Terrain(height_map=HeightMap(0.2 + slope * np.repeat(grid[:, None], 9, axis=1), (-1.0, -1.0), 0.25))
    start = go2.stance_q.copy()  # the stance tilted onto the slope: its feet, on z = 0, onto z = 0.2 + slope x
    start[:7] = pin.SE3ToXYZQUAT(pin.SE3(pin.utils.rotate("y", -np.arctan(slope)), np.array([0, 0, 0.2])) * pin.XYZQUATToSE3(start[:7]))
    problem = build_problem(go2, "se3", [Phase(tuple(go2.contact_groups), 0.3)], h=0.05, name="on-a-slope", start_q=start,
                            terrain=terrain)
    result = lietraj.solve(problem)
    assert result.converged, result.message
    report = simulate(result)
    assert report.executed and report.figures["settled_position_m"] < 5e-3, report.failed
    assert "final_position_m" in simulate(dataclasses.replace(result, terrain=None), controller="track").failed


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("extra, message", [(["--frequency", "0"], "must be positive"), (["--damping", "-1"], "must be positive"),
                                            (["--dt", "0.01"], "dt must be")])
def test_bad_gains_are_one_line_and_exit_2(go2_hop, tmp_path, capsys, extra, message):
    path = tmp_path / "hop.npz"
    save_result(go2_hop, path)
    assert main(["simulate", str(path), *extra]) == 2
    assert message in one_line_error(capsys)


def test_a_result_without_a_robot_spec_is_one_line_and_exit_2(go2_hop, tmp_path, capsys):
    path = tmp_path / "anonymous.npz"
    save_result(dataclasses.replace(go2_hop, robot="my-dog", robot_urdf=None, robot_spec=None), path)
    assert main(["simulate", str(path)]) == 2
    assert "keeps no robot spec" in one_line_error(capsys)


def test_contact_events_fill_bounces_not_flights():
    """A loss of contact of at most CHATTER_S is a bounce; a longer one is a take-off and a touch-down."""
    from lietraj.sim.run import _events

    times = 0.001 * np.arange(100)
    signal = np.ones(100, dtype=bool)
    signal[20:25] = False  # a 5 ms bounce
    signal[50:80] = False  # a 30 ms flight
    assert _events(signal, times, 20) == [("take-off", times[50]), ("touch-down", times[80])]
    assert len(_events(signal, times, 0)) == 4


def hop_over_hills(hop: lietraj.Result) -> lietraj.Result:
    """The hop with a height map as its terrain: z = 0 under the hop (within 0.2 mm), 10 cm hills from 1.5 m out."""
    grid = np.arange(17) * 0.25 - 2.0
    hills = 0.1 * (np.abs(grid[:, None]) >= 1.5) * np.sin(3.0 * grid[None, :]) ** 2
    return dataclasses.replace(hop, terrain=Terrain(height_map=HeightMap(hills, (-2.0, -2.0), 0.25)).to_dict())


def test_a_hop_on_a_height_map_simulates(go2_hop, tmp_path, capsys):
    """A result with a height map builds its heightfield and runs: executed, exit 0."""
    path = tmp_path / "hills.npz"
    save_result(hop_over_hills(go2_hop), path)
    assert main(["simulate", str(path)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "simulate -> executed"


def test_a_height_map_with_blocks_is_refused_in_one_line(go2_hop, tmp_path, capsys):
    """The heightfield is the map's alone: a map with blocks is bad input, not a world without the blocks."""
    both = Terrain([Block((1.0, 0.0), (0.4, 0.4), 0.1)], hilly().height_map).to_dict()
    path = tmp_path / "both.npz"
    save_result(dataclasses.replace(go2_hop, terrain=both), path)
    assert main(["simulate", str(path)]) == 2
    assert "a height map or blocks, not both" in one_line_error(capsys)


def test_json_report_states_the_verdict_and_the_gains(go2_hop, tmp_path, capsys):
    path = save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["simulate", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["executed"] and report["failed"] == [] and report["dt_s"] == 1e-3
    assert set(report["gains"]) == set(robot("go2").model.names[2:]) and all(kp > 0 and kd > 0 for kp, kd in report["gains"].values())


# ---------------------------------------------------------------- lietraj solve --simulate

def test_solve_simulate_puts_the_figures_into_the_summary(tmp_path, capsys):
    """A real solve of the Solo-12 hop from a task file, then its simulation: executed, exit 0, the figures in summary.json."""
    task = solo_task(tmp_path, durations=(0.1, 0.1, 0.1), h=0.02, dx=0.05)
    out = tmp_path / "out"
    assert main(["solve", str(task), "--simulate", "--out", str(out), "--quiet", "--no-viz"]) == 0
    printed = capsys.readouterr().out
    assert "simulate -> executed" in printed and printed.strip().splitlines()[-1].endswith("exit 0")
    simulation = json.loads((out / "summary.json").read_text())["simulation"]
    assert simulation["executed"] and not simulation["fell"] and simulation["failed"] == []
    assert simulation["final_position_m"] < 0.1 and simulation["contact_timing_s"] < 0.05
    assert {"final_rotation_rad", "clipped_step_fraction", "unplanned_contact_events", "gains"} <= set(simulation)
    assert not (out / "sim.png").exists()  # --no-viz


def _farther(hop: lietraj.Result) -> lietraj.Result:
    """The hop with its base moved 0.3 m further from take-off on, joints and torques kept (not executed)."""
    farther = dataclasses.replace(hop, q=hop.q.copy())
    take_off = int(np.argmin(hop.in_contact.all(axis=1)))
    farther.q[take_off:, 0] += 0.3 * np.minimum(1.0, np.arange(len(hop.q) - take_off) / 8)
    return farther


@pytest.mark.parametrize("verified, code", [(True, 5), (False, 4)])
def test_solve_simulate_not_executed_exits_5_after_the_verifier(go2_hop, tmp_path, monkeypatch, capsys, verified, code):
    """Not executed is 5, behind not verified (4): the first failing stage names the exit; the figures are written either way."""
    import lietraj.run
    from lietraj.cli import EXIT_CODES, SOLVE_EXITS, verdict_line

    plan = _farther(go2_hop)
    if not verified:
        plan = dataclasses.replace(plan, verify={"passed": False, "failed": ["ballistic_flight"]})
    monkeypatch.setattr(lietraj.run, "run_task", lambda *args, **kwargs: plan)
    out = tmp_path / "out"
    assert main(["solve", str(solo_task(tmp_path)), "--simulate", "--out", str(out), "--quiet"]) == code
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1] == verdict_line(code, SOLVE_EXITS[code])
    assert captured.err.strip().startswith(f"lietraj: {EXIT_CODES[code]}: ") and len(captured.err.strip().splitlines()) == 1
    simulation = json.loads((out / "summary.json").read_text())["simulation"]
    assert not simulation["executed"] and "final_position_m" in simulation["failed"]
    assert (out / "sim.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if code == 5:
        assert "in MuJoCo: " in captured.err and "final_position_m" in captured.err


def test_solve_simulate_goes_on_to_the_optimum_when_the_first_verified_plan_does_not_execute(go2_hop, tmp_path, monkeypatch,
                                                                                             capsys):
    """The verified stop's plan falls in MuJoCo: lietraj solve --simulate solves again to Ipopt's optimum and runs
    that; summary.json keeps the first plan's figures under first_verified, and the optimum's is the one written."""
    import lietraj.run

    early = _farther(go2_hop)
    early.options = {**go2_hop.options, "stopped_verified": True}
    stops = []

    def run_task(*args, stop, **kwargs):
        stops.append(stop)
        return early if stop == "verified" else go2_hop

    monkeypatch.setattr(lietraj.run, "run_task", run_task)
    out = tmp_path / "out"
    assert main(["solve", str(solo_task(tmp_path)), "--simulate", "--out", str(out), "--quiet", "--no-viz"]) == 0
    assert stops == ["verified", "converged"] and "solving again, to Ipopt's optimum" in capsys.readouterr().out
    record = json.loads((out / "summary.json").read_text())
    assert record["simulation"]["executed"] and record["iterations"] == go2_hop.iterations
    assert not record["first_verified"]["simulation"]["executed"] and record["first_verified"]["iterations"] == early.iterations
    assert np.array_equal(lietraj.load_result(out / "result.npz").q, go2_hop.q)


def test_a_simulation_that_stops_is_not_executed(go2_hop):
    from lietraj.solve_cli import solve_exit

    assert solve_exit(go2_hop, {"executed": False, "error": "the simulation diverged (non-finite state)"}) == (
        5, "in MuJoCo: the simulation diverged (non-finite state)")
    assert solve_exit(go2_hop, {"executed": True}) == (0, "")


_FLAT_MAP = "[terrain.height_map]\nheights = [" + ", ".join(["[0.0, 0.0, 0.0, 0.0]"] * 4) + "]\norigin = [-2.0, -2.0]\nresolution = 1.5\n"


def test_solve_simulate_runs_on_a_height_map(go2_hop, tmp_path, monkeypatch):
    """A task with a height map solves (here: the hop over hills, stubbed) and simulates on its heightfield: exit 0."""
    import lietraj.run

    monkeypatch.setattr(lietraj.run, "run_task", lambda *args, **kwargs: hop_over_hills(go2_hop))
    out = tmp_path / "out"
    task = solo_task(tmp_path, extra="[terrain]\n" + _FLAT_MAP)
    assert main(["solve", str(task), "--simulate", "--out", str(out), "--quiet", "--no-viz"]) == 0
    assert json.loads((out / "summary.json").read_text())["simulation"]["executed"]


def test_solve_simulate_refuses_a_height_map_with_blocks_before_the_solve(tmp_path, monkeypatch, capsys):
    import lietraj.run

    monkeypatch.setattr(lietraj.run, "run_task", lambda *args, **kwargs: pytest.fail("the solve must not start"))
    block = "[[terrain.blocks]]\ncenter = [1.5, 1.5]\nsize = [0.2, 0.2]\nheight = 0.1\n"
    task = solo_task(tmp_path, extra="[terrain]\n" + block + _FLAT_MAP)
    assert main(["solve", str(task), "--simulate", "--out", str(tmp_path / "out")]) == 2
    assert "a height map or blocks, not both" in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_ctrl_c_while_simulate_writes_its_player_leaves_no_half_file(go2_hop, tmp_path, monkeypatch):
    """Ctrl-C in the middle of writing --html: exit 130, and the file is not there at all (not half written)."""
    import lietraj.viz

    def interrupted_write(result, path, simulated=None):
        Path(path).write_text("<html>half")
        raise KeyboardInterrupt

    monkeypatch.setattr(lietraj.viz, "write_html", interrupted_write)
    save_result(go2_hop, tmp_path / "hop.npz")
    assert main(["simulate", str(tmp_path / "hop.npz"), "--html", str(tmp_path / "sim.html")]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hop.npz"]


def test_a_perturbation_scales_the_masses_and_sets_the_ground_friction():
    from lietraj.sim.model import build_model
    from lietraj.sim.perturbation import Perturbation

    sim = build_model(robot("go2"))
    mass, inertia = sim.model.body_mass.copy(), sim.model.body_inertia.copy()
    scale = np.linspace(0.95, 1.05, sim.model.nbody)
    Perturbation(mass_scale=scale, friction=0.7).apply(sim.model, sim.ground_geoms)
    np.testing.assert_allclose(sim.model.body_mass, mass * scale)
    np.testing.assert_allclose(sim.model.body_inertia, inertia * scale[:, None])
    assert np.all(sim.model.geom_friction[sim.ground_geoms, 0] == 0.7)
    with pytest.raises(ValueError, match="one factor per MuJoCo body"):
        Perturbation(mass_scale=scale[:-1]).apply(sim.model, sim.ground_geoms)


def test_a_push_moves_the_standing_robot_and_a_delay_hands_the_controller_older_states():
    """A 0.2 m/s push along x at 0.2 s: the base moves about 0.2 m/s x 1 ms a step at once (the controller then brings
    it back). With 2 ms of delay the controller at step i is given the state after step i - 3."""
    from lietraj.sim.perturbation import Perturbation

    plan = standing_plan()
    still = lietraj.simulate(plan, settle_s=0.0)
    pushed = lietraj.simulate(plan, settle_s=0.0, perturbation=Perturbation(push=(0.2, (0.2, 0.0, 0.0))))
    at = int(np.searchsorted(still.times, 0.2))
    assert np.allclose(pushed.q[: at - 1], still.q[: at - 1])
    moved = pushed.q[at + 5, 0] - still.q[at + 5, 0]
    assert 0.5 * 0.2 * 0.006 < moved < 1.5 * 0.2 * 0.006 and pushed.perturbation.push[0] == 0.2
    seen = []
    controller = make_controller("balance", plan, robot("go2"))
    recording = lambda t, q, v, plan: seen.append(q.copy()) or controller(t, q, v, plan)
    delayed = lietraj.simulate(plan, controller=recording, settle_s=0.0, perturbation=Perturbation(delay_s=0.002))
    np.testing.assert_array_equal(np.array(seen[10:20]), delayed.q[7:17])


def test_trials_draw_their_perturbations_from_the_seed_and_the_cli_reports_the_share(capsys):
    from lietraj.sim.trials import MASS_SPREAD, PUSH_SPEED, run_trials, stance_middles

    plan = standing_plan()
    first, again = run_trials(plan, 1, seed=3, settle_s=0.0)[0], run_trials(plan, 1, seed=3, settle_s=0.0)[0]
    assert first.perturbation.label == again.perturbation.label and np.array_equal(first.q, again.q)
    scale = first.perturbation.mass_scale
    assert scale[0] == 1.0 and np.all(np.abs(scale[1:] - 1) <= MASS_SPREAD) and np.ptp(scale[1:]) > 0
    assert np.isclose(np.linalg.norm(first.perturbation.push[1]), PUSH_SPEED) and first.perturbation.push[0] in stance_middles(plan)
    path = Path(tempfile.mkdtemp()) / "stand.npz"
    save_result(plan, path)
    code = main(["simulate", str(path), "--trials", "2"])
    out = capsys.readouterr().out
    assert "trials -> " in out and out.count(" seed ") == 2 and code in (0, 5)
    assert main(["simulate", str(path), "--trials", "0"]) == 2
