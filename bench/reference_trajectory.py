"""The paper authors' own G1 back-flip (their reference code, upatras-lar/se3_trajopt) as a lietraj trajectory file.

Runs the reference's unchanged example ``src/examples/agile_exps/humanoid_flip.py`` (imported at
run time with runpy; nothing of it is copied here), or loads a solution it saved, and writes the
solution in the JSON layout of docs/verification.md ("Trajectory files"), so that lietraj's
verifier can judge it against the reference's own URDF and contact frames.

What is converted, and how (read from the reference's code):

* q: the reference keeps the base as an se(3) log; its decoded solution is already Pinocchio's
  free-flyer format (x y z, quaternion x y z w, then the 29 joints, the same order as lietraj's g1).
* v, a: Pinocchio's (base twist in the base frame); its integration is lietraj's convention,
  v[k+1] = v[k] + h a[k], q[k+1] = q[k] (+) h v[k+1]; its dynamics are lietraj's "node" form
  RNEA(q_k, v_k, a_k) - J^T f_k.
* forces: its 3D point forces act at the origins of the contact frames but are expressed in each
  frame's LOCAL axes (it rotates them by oMf before its friction pyramid); written here rotated
  to the world frame. The contact frames are URDF links of its g1_29dof.urdf: four sole corners
  per foot (``{left,right}_foot_{upper,lower}_{left,right}``, on the ankle-roll links) and one
  point per hand (``{left,right}_hand_point_contact``, never in contact in this task).
* tau: the reference has no torque variable (torques are the joint rows of its dynamics
  residual); computed here by inverse dynamics, RNEA(q, v, a) - J^T f (LOCAL_WORLD_ALIGNED),
  joint rows. When the solve is run here, also compared with the reference's own residual.

Run with the REFERENCE venv (after ../shared/reference/setup, README there), from its checkout,
with LIETRAJ the root of this project:

    LIETRAJ=$PWD; cd ~/.cache/lietraj-reference/se3_trajopt
    PYTHONPATH=src:$HOME/.cache/lietraj-reference/shim REFBASE_KEEP_IPOPT_LOG=/tmp/refflip/ipopt.txt \\
        ~/.cache/lietraj-reference/venv/bin/python $LIETRAJ/bench/reference_trajectory.py --out /tmp/refflip/backflip.json
    # or, from a solution it saved before (trajopt_solutions_batch/backflip/*.json, written next to --out):
    ...python $LIETRAJ/bench/reference_trajectory.py --load SAVED.json --out /tmp/refflip/backflip.json

then verify with lietraj (its own Python, from the project root):

    python -m lietraj.cli verify /tmp/refflip/backflip.json \\
        --urdf ~/.cache/lietraj-reference/se3_trajopt/src/robots/g1/g1/urdf/g1_29dof.urdf [--json]

(the contact frames default to the file's contact_names, which are frames of that URDF).
"""

import argparse
import json
import os
import runpy
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

REFERENCE = Path(os.environ.get("LIETRAJ_REFERENCE", Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lietraj-reference"))
EXAMPLE = "src/examples/agile_exps/humanoid_flip.py"


def solve(checkout: Path, workdir: Path) -> dict:
    """Run the reference's back-flip script unchanged in ``workdir``; its module globals."""
    os.chdir(workdir)  # it writes ipopt_output.txt and trajopt_solutions_batch/ to the working directory
    sys.argv = [str(checkout / EXAMPLE)]  # its params module parses sys.argv (no --vis: no viewer)
    return runpy.run_path(str(checkout / EXAMPLE), run_name="__main__")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("/tmp/refflip/backflip.json"))
    parser.add_argument("--load", type=Path, default=None, help="a solution the reference saved (save_solution) instead of solving")
    parser.add_argument("--reference", type=Path, default=REFERENCE / "se3_trajopt", help="the patched reference checkout")
    args = parser.parse_args()
    args.out = args.out.resolve()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    load = args.load.resolve() if args.load else None
    sys.path.insert(0, str(args.reference / "src"))

    if load is None:
        run = solve(args.reference, args.out.parent)
        robot, nodes = run["robot"], run["result"]["nodes"]
        start_q, target_q = run["q"], run["qf"]  # the script's start (G1.go_neutral()) and target (x = -0.5)
        info = {"iterations": run["result"]["iter_count"], "status": run["opti"].info["status"],
                "status_msg": run["opti"].info["status_msg"].decode(), "solve_time_s": run["result"]["solve_time"]}
    else:
        from robots.g1.G1Wrapper import G1

        saved = json.loads(load.read_text())
        robot, run = G1(), None
        nodes = [{k: (np.asarray(v) if k != "forces" else {f: np.asarray(x) for f, x in v.items()}) for k, v in n.items()}
                 for n in saved["solution"]["nodes"]]
        start_q, target_q = nodes[0]["q"], nodes[-1]["q"]  # both fixed by the reference's bounds (lb = ub)
        info = {"iterations": saved["info"]["iterations"], "status": saved["info"]["solved"], "solve_time_s": saved["info"]["solve_time"]}

    model, data = robot.model, robot.model.createData()
    names = robot.left_foot_frames + robot.right_foot_frames + robot.left_gripper_frames + robot.right_gripper_frames
    frames = [model.getFrameId(n) for n in names]
    n, p = len(nodes), len(names)
    q = np.array([nd["q"] for nd in nodes])
    v = np.array([nd["v"] for nd in nodes])
    a = np.array([nd["a"] for nd in nodes])
    dts = np.array([nd["dt"] for nd in nodes])
    forces, in_contact = np.zeros((n, p, 3)), np.zeros((n, p), dtype=bool)
    tau, base_residual = np.zeros((n, model.nv - 6)), np.zeros(n)
    for k, nd in enumerate(nodes):
        generalized = pin.rnea(model, data, q[k], v[k], a[k])
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        for j, (name, fid) in enumerate(zip(names, frames)):
            if name in nd["forces"]:
                in_contact[k, j] = True
                forces[k, j] = data.oMf[fid].rotation @ np.asarray(nd["forces"][name])  # local axes -> world
                jac = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                generalized -= jac.T @ forces[k, j]
        tau[k], base_residual[k] = generalized[6:], np.abs(generalized[:6]).max()

    if run is not None:  # the reference's own dynamics residual (its rows are RNEA with its forces)
        opti = run["opti"]
        c = opti.constraints(opti.sol)
        own = np.array([c[node.c_dh_id] for node in opti.nodes])
        info["tau_vs_reference_residual"] = float(np.abs(own[:, 6:] - tau).max())
        info["reference_base_residual"] = float(np.abs(own[:, :6]).max())

    h = float(dts[0])
    flight = np.flatnonzero(~in_contact.any(axis=1))
    force_limit = 1.5 * pin.computeTotalMass(model) * float(np.linalg.norm(model.gravity.linear))
    record = {
        "format": "lietraj-trajectory", "format_version": 1, "robot": "g1",
        "robot_urdf": str(args.reference / "src/robots/g1/g1/urdf/g1_29dof.urdf"),  # the URDF to verify with
        "friction_coefficient": 0.9, "force_limit": force_limit, "dynamics": "node",
        "start_q": np.asarray(start_q).tolist(), "target_q": np.asarray(target_q).tolist(),
        "contact_names": names, "times": np.concatenate([[0.0], np.cumsum(dts[:-1])]).tolist(),
        "q": q.tolist(), "v": v.tolist(), "a": a.tolist(), "tau": tau.tolist(),
        "forces": forces.tolist(), "in_contact": in_contact.tolist(),
    }
    args.out.write_text(json.dumps(record))
    summary = info | {
        "out": str(args.out), "nodes": n, "h": h, "dt_range": [float(dts.min()), float(dts.max())],
        "flight_nodes": [int(flight[0]), int(flight[-1])] if len(flight) else None,
        "flight_nodes_count": int(len(flight)), "flight_s_nodes_times_h": len(flight) * h,
        "flight_s_takeoff_to_touchdown": (len(flight) + 1) * h,  # last stance node to first landing node
        "max_base_angular_velocity_flight": float(np.linalg.norm(v[flight, 3:6], axis=1).max()),
        "max_joint_acceleration_flight": float(np.abs(a[flight, 6:]).max()),
        "max_abs_tau": float(np.abs(tau).max()), "max_base_residual_recomputed": float(base_residual.max()),
        "force_limit": force_limit,
    }
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
