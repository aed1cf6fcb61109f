"""A task of the paper authors' reference code (upatras-lar/se3_trajopt) as a lietraj trajectory file.

Runs one of the reference's unchanged examples (``src/examples/agile_exps/*.py``, imported at run
time with runpy; nothing of it is copied here), or loads a solution it saved, and writes the
solution in the JSON layout of docs/verification.md ("Trajectory files"), so that lietraj's
verifier can judge it against the reference's own URDF and contact frames.

    TASK        example            robot  its URDF (in the checkout)                save name
    backflip    humanoid_flip.py   G1     src/robots/g1/g1/urdf/g1_29dof.urdf      backflip
    handstand   handstand.py       Talos  src/robots/talos/talos/urdf/talos.urdf   handstand
    big-jump    humanoid_jump.py   Talos  (the same)                                jump
    hopscotch   hopscotch.py       Talos                                            hopscotch
    walk        walk.py            Talos                                            walk
    sideflip    quad_sideflip.py   Go2    src/robots/go2/go2/urdf/go2.urdf         sideflip

What is converted, and how (read from the reference's code):

* q: the reference keeps the base as an se(3) log; its decoded solution is Pinocchio's free-flyer
  format (x y z, quaternion x y z w) followed by the joints in ITS model's order: the model of its
  own URDF, whose root is the URDF's ``floating_base_joint``. For the G1 and the Go2 that is the
  order of lietraj's robots; its Talos has no gripper joints (nq 37, where lietraj's talos, with
  ``gripper_{left,right}_joint``, has 39). The file therefore names the robot ``reference-ROBOT``
  and keeps the reference URDF's path and contact frames, so that ``lietraj verify FILE`` (or
  ``--urdf`` that URDF) rebuilds the reference's model and never lietraj's.
* v, a: Pinocchio's (base twist in the base frame); its integration is lietraj's convention,
  v[k+1] = v[k] + h a[k], q[k+1] = q[k] (+) h v[k+1]; its dynamics are lietraj's "node" form
  RNEA(q_k, v_k, a_k) - J^T f_k.
* forces: its 3D point forces act at the origins of the contact frames but are expressed in each
  frame's LOCAL axes (it rotates them by oMf before its friction pyramid); written here rotated
  to the world frame. The contact frames are frames of its URDF (the wrapper's
  ``{left,right}_foot_frames`` and ``{left,right}_gripper_frames``): on the G1 four sole corners
  per foot and one point per hand, on Talos four sole corners per foot (``left_mm`` ...) and
  ``gripper_{left,right}_inner_single_link``, on the Go2 the four feet.
* tau: the reference has no torque variable (torques are the joint rows of its dynamics
  residual); computed here by inverse dynamics, RNEA(q, v, a) - J^T f (LOCAL_WORLD_ALIGNED),
  joint rows. When the solve is run here, also compared with the reference's own residual.
* friction: the example's terrain mu (``terrain.mu`` of its run; the handstand's is 0.6, the
  others' 0.9); force limit 1.5 m g, the reference's.

The printed summary adds what the handstand question needs: the lowest joint origin over all
nodes (and the base's and the head's), and the share of nodes at which the base is upside down
(R_zz < 0) over the span with no foot in contact, from its first node to the first node with a
foot back (the handstand's k1..k2, over which its example hints pitch pi).

Run with the REFERENCE venv (after ../shared/reference/setup, README there), with LIETRAJ the root
of this project:

    LIETRAJ=$PWD; cd ~/.cache/lietraj-reference/se3_trajopt
    PYTHONPATH=src:$HOME/.cache/lietraj-reference/shim REFBASE_KEEP_IPOPT_LOG=/tmp/ref/ipopt.txt \\
        ~/.cache/lietraj-reference/venv/bin/python $LIETRAJ/bench/reference_trajectory.py handstand --out /tmp/ref/handstand.json
    # or, from a solution it saved before (trajopt_solutions_batch/SAVE_NAME/*.json, written next to --out):
    ...python $LIETRAJ/bench/reference_trajectory.py handstand --load SAVED.json --out /tmp/ref/handstand.json

then verify with lietraj (its own Python, from the project root):

    python -m lietraj.cli verify /tmp/ref/handstand.json \\
        --urdf ~/.cache/lietraj-reference/se3_trajopt/src/robots/talos/talos/urdf/talos.urdf [--json]

(the contact frames default to the file's contact_frames, which are frames of that URDF).
"""

import argparse
import importlib
import json
import os
import runpy
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

REFERENCE = Path(os.environ.get("LIETRAJ_REFERENCE", Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lietraj-reference"))

# task: (example script, robot wrapper module, class, URDF, robot, friction of its terrain when loading a saved solution)
TALOS = ("robots.talos.TalosWrapper", "Talos", "src/robots/talos/talos/urdf/talos.urdf", "talos")
TASKS = {
    "backflip": ("src/examples/agile_exps/humanoid_flip.py", "robots.g1.G1Wrapper", "G1", "src/robots/g1/g1/urdf/g1_29dof.urdf", "g1", 0.9),
    "handstand": ("src/examples/agile_exps/handstand.py", *TALOS, 0.6),
    "big-jump": ("src/examples/agile_exps/humanoid_jump.py", *TALOS, 0.9),
    "hopscotch": ("src/examples/agile_exps/hopscotch.py", *TALOS, 0.9),
    "walk": ("src/examples/agile_exps/walk.py", *TALOS, 0.9),
    "sideflip": ("src/examples/agile_exps/quad_sideflip.py", "robots.go2.Go2Wrapper", "Go2", "src/robots/go2/go2/urdf/go2.urdf", "go2", 0.9),
}


def solve(checkout: Path, example: str, workdir: Path) -> dict:
    """Run the reference's example script unchanged in ``workdir``; its module globals."""
    os.chdir(workdir)  # it writes ipopt_output.txt and trajopt_solutions_batch/ to the working directory
    sys.argv = [str(checkout / example)]  # its params module parses sys.argv (no --vis: no viewer)
    return runpy.run_path(str(checkout / example), run_name="__main__")


def feet_off_span(in_contact: np.ndarray, feet: np.ndarray) -> tuple[int, int] | None:
    """(first node with no foot in contact, first node after it with a foot back), or None."""
    off = np.flatnonzero(~in_contact[:, feet].any(axis=1))
    if not len(off):
        return None
    return int(off[0]), int(min(off[-1] + 1, len(in_contact) - 1))


def lowest_origins(model: pin.Model, q: np.ndarray) -> dict:
    """The lowest joint origin over all nodes (name, node, z), and the lowest z of the base and of the head joints."""
    data = model.createData()
    z = np.zeros((len(q), model.njoints - 1))
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        z[k] = [data.oMi[j].translation[2] for j in range(1, model.njoints)]
    names = list(model.names)[1:]
    k, j = np.unravel_index(np.argmin(z), z.shape)
    head = [i for i, n in enumerate(names) if n.startswith("head")]
    return {"lowest_joint_origin": {"joint": names[j], "node": int(k), "z_m": float(z[k, j])},
            "lowest_base_z_m": float(z[:, 0].min()),
            "lowest_head_joint_z_m": float(z[:, head].min()) if head else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", nargs="?", default="backflip", choices=sorted(TASKS))
    parser.add_argument("--out", type=Path, default=None, help="the trajectory file (default /tmp/ref/TASK.json)")
    parser.add_argument("--load", type=Path, default=None, help="a solution the reference saved (save_solution) instead of solving")
    parser.add_argument("--reference", type=Path, default=REFERENCE / "se3_trajopt", help="the patched reference checkout")
    args = parser.parse_args()
    example, module, cls, urdf, robot_name, saved_mu = TASKS[args.task]
    args.out = (args.out or Path(f"/tmp/ref/{args.task}.json")).resolve()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    load = args.load.resolve() if args.load else None
    sys.path.insert(0, str(args.reference / "src"))

    if load is None:
        run = solve(args.reference, example, args.out.parent)
        robot, nodes = run["robot"], run["result"]["nodes"]
        start_q, target_q = run["q"], run["qf"]  # the script's start (go_neutral()) and target
        mu = float(run["terrain"].mu)
        info = {"iterations": run["result"]["iter_count"], "status": run["opti"].info["status"],
                "status_msg": run["opti"].info["status_msg"].decode(), "solve_time_s": run["result"]["solve_time"]}
    else:
        robot, run, mu = getattr(importlib.import_module(module), cls)(), None, saved_mu
        saved = json.loads(load.read_text())
        nodes = [{k: (np.asarray(v) if k != "forces" else {f: np.asarray(x) for f, x in v.items()}) for k, v in n.items()}
                 for n in saved["solution"]["nodes"]]
        start_q, target_q = nodes[0]["q"], nodes[-1]["q"]  # both fixed by the reference's bounds (lb = ub)
        info = {"iterations": saved["info"]["iterations"], "status": saved["info"]["solved"], "solve_time_s": saved["info"]["solve_time"],
                "loaded": str(load)}

    model, data = robot.model, robot.model.createData()
    feet_names = robot.left_foot_frames + robot.right_foot_frames
    names = feet_names + robot.left_gripper_frames + robot.right_gripper_frames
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
        "format": "lietraj-trajectory", "format_version": 1, "robot": f"reference-{robot_name}",
        "robot_urdf": str(args.reference / urdf),  # the URDF to verify with
        "contact_frames": {name: [name, [0.0, 0.0, 0.0]] for name in names},  # frames of that URDF
        "friction_coefficient": mu, "force_limit": force_limit, "dynamics": "node",
        "start_q": np.asarray(start_q).tolist(), "target_q": np.asarray(target_q).tolist(),
        "contact_names": names, "times": np.concatenate([[0.0], np.cumsum(dts[:-1])]).tolist(),
        "q": q.tolist(), "v": v.tolist(), "a": a.tolist(), "tau": tau.tolist(),
        "forces": forces.tolist(), "in_contact": in_contact.tolist(),
    }
    args.out.write_text(json.dumps(record))
    span = feet_off_span(in_contact, np.arange(len(feet_names)))
    up = np.array([pin.XYZQUATToSE3(qk[:7]).rotation[2, 2] for qk in q])
    summary = info | {
        "task": args.task, "out": str(args.out), "robot_urdf": record["robot_urdf"], "nq": model.nq, "nodes": n, "h": h,
        "dt_range": [float(dts.min()), float(dts.max())], "friction_coefficient": mu,
        "flight_nodes": [int(flight[0]), int(flight[-1])] if len(flight) else None,
        "flight_nodes_count": int(len(flight)), "flight_s_nodes_times_h": len(flight) * h,
        "flight_s_takeoff_to_touchdown": (len(flight) + 1) * h if len(flight) else None,  # last stance node to first landing node
        "feet_off_span_nodes": span,
        "upside_down_fraction_feet_off_span": None if span is None else float(np.mean(up[span[0]:span[1] + 1] < 0.0)),
        "max_base_angular_velocity_flight": float(np.linalg.norm(v[flight, 3:6], axis=1).max()) if len(flight) else None,
        "max_joint_acceleration_flight": float(np.abs(a[flight, 6:]).max()) if len(flight) else None,
        "max_abs_tau": float(np.abs(tau).max()), "max_base_residual_recomputed": float(base_residual.max()),
        "force_limit": force_limit,
    } | lowest_origins(model, q)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
