"""Shared fixtures: a synthetic Go2 result that needs no solver, and one small real hop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from lietraj.result import Result
from lietraj.robots import GRAVITY, load_robot


def make_synthetic_result(n_nodes: int = 21, duration: float = 1.0) -> Result:
    """Go2 from its stance pose: the base walks forward, bobs, pitches and yaws; a trot-like schedule.

    Kinematics are consistent (positions from forward kinematics, velocities from
    finite differences); forces and torques are plausible fakes.
    """
    robot = load_robot("go2")
    model, data = robot.model, robot.model.createData()
    times = np.linspace(0.0, duration, n_nodes)
    s = times / duration
    q = np.tile(robot.stance_q, (n_nodes, 1))
    q[:, 0] = 0.4 * s
    q[:, 2] += 0.05 * np.sin(2 * np.pi * s)
    for k, (pitch, yaw) in enumerate(zip(0.25 * np.sin(2 * np.pi * s), 1.2 * s)):
        q[k, 3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, pitch, yaw)).coeffs()
    q[:, 7:] += 0.3 * np.sin(2 * np.pi * s)[:, None] * np.resize([0.0, 1.0, -1.0], model.nq - 7)
    dt = np.diff(times)
    v = np.zeros((n_nodes, model.nv))
    v[:-1] = [pin.difference(model, q[k], q[k + 1]) / dt[k] for k in range(n_nodes - 1)]
    v[-1] = v[-2]
    a = np.gradient(v, times, axis=0)
    limits = model.effortLimit[6:]
    tau = 0.6 * limits * np.sin(2 * np.pi * s[:, None] + np.arange(model.nv - 6))

    names = robot.contact_points
    in_contact = np.ones((n_nodes, len(names)), dtype=bool)
    swing = (s > 0.3) & (s < 0.6)
    in_contact[swing, 0] = in_contact[swing, 3] = False  # FL and RR swing
    in_contact[(s > 0.42) & (s < 0.53)] = False  # a short flight phase
    weight = robot.mass * GRAVITY
    forces = np.zeros((n_nodes, len(names), 3))
    share = weight / np.maximum(in_contact.sum(axis=1, keepdims=True), 1)
    forces[..., 2] = np.where(in_contact, share * (1 + 0.2 * np.sin(4 * np.pi * s))[:, None], 0.0)
    forces[..., 0] = 0.1 * forces[..., 2]
    positions = np.zeros_like(forces)
    for k in range(n_nodes):
        pin.framesForwardKinematics(model, data, q[k])
        positions[k] = [data.oMf[robot.frame_id(n)].translation for n in names]

    decision = np.concatenate([q.ravel(), v.ravel(), forces.ravel()])
    return Result(
        task="synthetic_trot",
        robot="go2",
        representation="se3",
        status=0,
        message="Algorithm terminated successfully at a locally optimal point, satisfying the convergence tolerances (can be specified by options).",
        converged=True,
        iterations=42,
        obj_evals=57,
        grad_evals=43,
        con_evals=57,
        jac_evals=43,
        cost=1.2345678901234567,
        constraint_violation=3.1e-9,
        wall_time_s=2.75,
        callback_time_s=1.9,
        n_nodes=n_nodes,
        n_variables=decision.size,
        n_constraints=812,
        jac_nnz=15403,
        times=times,
        q=q,
        v=v,
        a=a,
        tau=tau,
        contact_names=names,
        forces=forces,
        positions=positions,
        in_contact=in_contact,
        decision=decision,
        options={"tol": 1e-6, "max_iter": 500, "linear_solver": "mumps", "warm_start": False},
        interrupted=False,
        task_done=True,
        flip_angle_rad=None,
        verify={"dynamics_residual": 2.5e-8, "friction_margin": 0.12},
    )


@pytest.fixture(scope="session")
def synthetic_result() -> Result:
    """A 21-node, 1 s Go2 trajectory with fake forces (built once per session)."""
    return make_synthetic_result()


def go2_hop_problem(representation: str = "se3"):
    """Go2 hops 10 cm forward: 0.2 s stance, 0.16 s flight (8 intervals), 0.2 s stance at h = 0.02 s."""
    from lietraj import Phase, Target, build_problem

    robot = load_robot("go2")
    feet = tuple(robot.contact_groups)
    return build_problem(robot, representation, [Phase(feet, 0.2), Phase((), 0.16), Phase(feet, 0.2)], h=0.02,
                         target=Target((0.1, 0.0, 0.0)), name="hop")


@pytest.fixture(scope="session")
def go2_hop() -> Result:
    """That hop solved with se3 to Ipopt's optimum (about a second; the solve judges and verifies it, as run_task
    does): its rows hold to 1e-8, where the first verified iterate holds them only to Ipopt's 1e-4."""
    import lietraj

    problem = go2_hop_problem()
    result = lietraj.solve(problem, stop="converged")
    assert result.converged, result.message
    return result
