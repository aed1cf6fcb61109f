"""How much of a plan's take-off MuJoCo reproduces under the plan's own torques, and how fast its feet move while pushed.

For each result (``lietraj solve --out`` folders or .npz files): MuJoCo starts from the plan's own state LEAD s before
its first take-off (the reference of :class:`lietraj.sim.control.PlanReference`) and runs the plan's torques alone
(no feedback) to the take-off; it prints the share of the plan's change of centroidal angular momentum over that time
that MuJoCo gave (the projection of MuJoCo's change on the plan's), both momenta, and the largest acceleration of a
contact point at the last node the plan holds it (J a + dJ v: zero under a rigid contact, which the ground pushes).

    pip install . && python bench/take_off_push.py runs/go2-sideflip-verified-se3 [--lead 0.025 0.05 0.1]

docs/simulation.md ("The take-off at rest, and LQR along the plan") has the figures of the free, on_ground and
at_rest take-offs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from lietraj.io import load_result
from lietraj.result import Result
from lietraj.robots import Robot, robot_of
from lietraj.sim.control import PlanReference
from lietraj.sim.model import plan_model, to_mujoco, to_pinocchio


def reference_state(reference: PlanReference, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's (q, v, joint torques) at time t, Pinocchio's."""
    joints, rates, tau = reference(t)
    placement, twist = reference.base(t)
    return np.r_[pin.SE3ToXYZQUAT(placement), joints], np.r_[twist, rates], tau


def take_off_node(result: Result) -> int:
    """The first node with no point in contact after one with some."""
    in_contact = np.asarray(result.in_contact, dtype=bool).any(axis=1)
    return int(np.flatnonzero(~in_contact[1:] & in_contact[:-1])[0] + 1)


def reproduced(result: Result, robot: Robot, lead: float, dt: float = 1e-3, substeps: int = 4) -> tuple[float, np.ndarray, np.ndarray]:
    """(share of the plan's angular-momentum change MuJoCo gave, MuJoCo's angular momentum, the plan's) at the take-off."""
    reference, flight = PlanReference(result), take_off_node(result)
    t_off = float(result.grid.hold_starts[flight])
    sim = plan_model(result, robot, dt / substeps)
    data, model, pdata = mujoco.MjData(sim.model), robot.model, robot.model.createData()
    t = t_off - lead
    q, v, _ = reference_state(reference, t)
    data.qpos[:], data.qvel[:] = to_mujoco(q, v)
    mujoco.mj_forward(sim.model, data)
    start = pin.computeCentroidalMomentum(model, pdata, q, v).angular.copy()
    while t < t_off - 1e-9:
        data.ctrl[:] = reference(t + 0.5 * dt)[2]
        mujoco.mj_step(sim.model, data, substeps)
        t += dt
    simulated = pin.computeCentroidalMomentum(model, pdata, *to_pinocchio(data.qpos, data.qvel)).angular.copy()
    planned = pin.computeCentroidalMomentum(model, pdata, *reference_state(reference, t_off)[:2]).angular.copy()
    change = planned - start
    return float((simulated - start) @ change / (change @ change)), simulated, planned


def pushed_foot_acceleration(result: Result, robot: Robot) -> float:
    """m/s^2, the largest acceleration of a point at the last node the plan holds it before its first take-off."""
    k = take_off_node(result) - 1
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, *(np.asarray(x, dtype=float)[k] for x in (result.q, result.v, result.a)))
    pin.updateFramePlacements(model, data)
    held = np.asarray(result.in_contact, dtype=bool)[k]
    return max(float(np.linalg.norm(pin.getFrameClassicalAcceleration(model, data, robot.frame_id(name), pin.LOCAL_WORLD_ALIGNED).linear))
               for name, touching in zip(result.contact_names, held) if touching)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", nargs="+", type=Path, help="result.npz files or the folders that hold them")
    parser.add_argument("--lead", nargs="+", type=float, default=[0.025, 0.05, 0.1], help="s before the take-off (default 0.025 0.05 0.1)")
    args = parser.parse_args()
    for path in args.results:
        result = load_result(path / "result.npz" if path.is_dir() else path)
        robot = robot_of(result)
        print(f"{path}: take_off = {(result.options or {}).get('take_off', 'free')}, a held point's acceleration at the last contact "
              f"node {pushed_foot_acceleration(result, robot):.1f} m/s^2")
        for lead in args.lead:
            share, simulated, planned = reproduced(result, robot, lead)
            print(f"  from {lead:g} s before: {share:.2f} of the plan's angular momentum change; MuJoCo {np.round(simulated, 2)}, "
                  f"plan {np.round(planned, 2)} N m s")


if __name__ == "__main__":
    main()
