"""The reference's big-jump NLP at its warm start, dumped to JSON (step 1 of bench/big_jump_sides.py).

Runs the reference's unchanged example ``src/examples/agile_exps/humanoid_jump.py`` (with runpy; nothing
of it is copied here) with ``NLTrajOpt.solve`` replaced, for the run, by a stub that keeps the NLP object
and stops the script before Ipopt starts (``--solve`` lets the real solve run, to count its iterations).
Writes, for lietraj's side to compare:

* ``model``: total mass, per joint (Pinocchio's model: the inertia of the bodies each joint carries)
  mass, CoM lever, rotational inertia, and limits (position, velocity, effort);
* ``contact_frames``: each contact frame's parent joint, placement in it, and world position at the start;
* ``stance``: the start pose (``robot.go_neutral()``) and the target (``qf``);
* ``nlp``: per node its contact frames; the variables' labels, bounds and warm start x0; the rows' labels,
  bounds and values at x0 and at x0 with Ipopt's fixed variables (lb == ub) set to their value.

Run with the REFERENCE venv, from its checkout (LIETRAJ: this project's root):

    LIETRAJ=$PWD; cd ~/.cache/lietraj-reference/se3_trajopt
    PYTHONPATH=src:$HOME/.cache/lietraj-reference/shim \\
        ~/.cache/lietraj-reference/venv/bin/python $LIETRAJ/bench/big_jump_reference_dump.py --out /tmp/bigjump/reference.json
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
EXAMPLE = "src/examples/agile_exps/humanoid_jump.py"


class Stop(Exception):
    pass


def run_example(checkout: Path, workdir: Path, real_solve: bool):
    """The example's NLTrajOpt object (and the solve's iterations if ``real_solve``)."""
    sys.path.insert(0, str(checkout / "src"))
    sys.argv = [str(checkout / EXAMPLE)]  # its params module parses sys.argv on import (no --vis: no viewer)
    from nltrajopt.trajectory_optimization import NLTrajOpt

    kept = {}
    original = NLTrajOpt.solve

    def stub(self, *args, **kwargs):
        kept["opti"] = self
        if not real_solve:
            raise Stop
        out = original(self, *args, **kwargs)
        kept["iterations"], kept["status"] = out["iter_count"], self.info["status"]
        kept["status_msg"] = self.info["status_msg"].decode()
        raise Stop

    NLTrajOpt.solve = stub
    os.chdir(workdir)  # it writes ipopt_output.txt and trajopt_solutions_batch/ there
    try:
        runpy.run_path(str(checkout / EXAMPLE), run_name="__main__")
    except Stop:
        pass
    finally:
        NLTrajOpt.solve = original
    return kept


def labels(opti):
    """(variable labels, row labels): one string per entry, 'kind k [frame] [index]'."""
    var = [None] * opti.vars_dim
    con = [None] * opti.cons_dim
    con[0] = "time_total -1"

    def put(target, sl, kind, k, frame=None):
        for i, index in enumerate(range(sl.start, sl.stop)):
            target[index] = f"{kind} {k}" + (f" {frame}" if frame else "") + f" {i}"

    for node in opti.nodes:
        k = node.k
        put(var, node.dt_id, "dt", k)
        put(var, node.q_id, "q", k)
        put(var, node.vq_id, "v", k)
        put(var, node.aq_id, "a", k)
        for f in node.contact_phase_fnames:
            put(var, node.forces_ids[f], "force", k, f)
            put(var, node.contact_pos_ids[f], "position", k, f)
        put(con, node.c_q_integration_id, "q_integration", k)
        put(con, node.c_vq_integration_id, "v_integration", k)
        put(con, node.c_dh_id, "dynamics", k)
        for f in node.contact_phase_fnames:
            sl = node.c_friction_ids[f]
            for i, name in enumerate(["friction", "friction", "friction", "friction", "force_z_nonnegative", "force_norm"]):
                con[sl.start + i] = f"{name} {k} {f} {i}"
            put(con, node.c_contact_kinematics_ids[f], "kinematics", k, f)
            put(con, node.c_delta_force_ids[f], "force_rate", k, f)
        for f in node.contact_fnames:
            put(con, node.c_z_ids[f], "height" if f in node.contact_phase_fnames else "clearance", k, f)
            if f in node.contact_phase_fnames:
                put(con, node.c_vel_ids[f], "no_slip", k, f)
    return var, con


def finite(values):
    return [None if v is None or not np.isfinite(v) else float(v) for v in values]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("/tmp/bigjump/reference.json"))
    parser.add_argument("--reference", type=Path, default=REFERENCE / "se3_trajopt")
    parser.add_argument("--solve", action="store_true", help="also run the reference's solve (its iterations)")
    args = parser.parse_args()
    args.out = args.out.resolve()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    kept = run_example(args.reference.resolve(), args.out.parent, args.solve)
    opti = kept["opti"]
    model = opti.model
    data = model.createData()

    lb = np.array([-np.inf if v is None else v for v in opti.lb], dtype=float)
    ub = np.array([np.inf if v is None else v for v in opti.ub], dtype=float)
    clb = np.array([-np.inf if v is None else v for v in opti.clb], dtype=float)
    cub = np.array([np.inf if v is None else v for v in opti.cub], dtype=float)
    x0 = np.array(opti.x0, dtype=float)
    fixed = lb == ub
    x_fixed = x0.copy()
    x_fixed[fixed] = lb[fixed]
    g0 = opti.constraints(x0)
    g_fixed = opti.constraints(x_fixed)
    var_labels, con_labels = labels(opti)

    q_start = x0[opti.nodes[0].q_id]
    from nltrajopt.se3tangent import q_tan2pin  # the reference's own decoding of its coordinates
    q_start_pin = q_tan2pin(q_start)
    q_target_pin = q_tan2pin(x0[opti.nodes[-1].q_id])
    pin.framesForwardKinematics(model, data, q_start_pin)
    frames = opti.nodes[0].contact_fnames
    contact_frames = {}
    for f in frames:
        fid = model.getFrameId(f)
        frame = model.frames[fid]
        contact_frames[f] = {"parent_joint": model.names[frame.parentJoint], "parent_frame": model.frames[frame.parentFrame].name,
                             "placement_in_joint": frame.placement.translation.tolist(),
                             "rotation_in_joint": frame.placement.rotation.tolist(),
                             "world_at_start": data.oMf[fid].translation.tolist(),
                             "world_rotation_at_start": data.oMf[fid].rotation.tolist()}
    joints = {}
    for j in range(1, model.njoints):
        jm, inertia = model.joints[j], model.inertias[j]
        iq, iv = jm.idx_q, jm.idx_v
        joints[model.names[j]] = {
            "mass": inertia.mass, "lever": inertia.lever.tolist(), "inertia": inertia.inertia.tolist(),
            "nq": jm.nq, "lower": finite(model.lowerPositionLimit[iq:iq + jm.nq]), "upper": finite(model.upperPositionLimit[iq:iq + jm.nq]),
            "velocity": finite(model.velocityLimit[iv:iv + jm.nv]), "effort": finite(model.effortLimit[iv:iv + jm.nv])}
    out = {
        "source": EXAMPLE,
        "solve": {k: kept[k] for k in ("iterations", "status", "status_msg") if k in kept},
        "model": {"name": model.name, "nq": model.nq, "nv": model.nv, "total_mass": pin.computeTotalMass(model), "joints": joints},
        "contact_frames": contact_frames,
        "stance": {"start_q": q_start_pin.tolist(), "target_q": q_target_pin.tolist()},
        "nlp": {
            "K": opti.K, "dt": opti.dt, "node_contacts": [list(n.contact_phase_fnames) for n in opti.nodes],
            "variable_labels": var_labels, "lb": finite(lb), "ub": finite(ub), "x0": x0.tolist(),
            "row_labels": con_labels, "clb": finite(clb), "cub": finite(cub), "g_x0": g0.tolist(), "g_fixed": g_fixed.tolist(),
        },
    }
    args.out.write_text(json.dumps(out))
    print(f"wrote {args.out}: K {opti.K}, {opti.vars_dim} variables ({int(fixed.sum())} fixed), {opti.cons_dim} rows"
          + (f"; solve: {out['solve']}" if out["solve"] else ""))


if __name__ == "__main__":
    main()
