"""Which of our handstand's differences from the paper's decides its row (issue 21, item 1).

The study's handstand (problems/handstand.toml, the paper's formulation otherwise) differs from the
reference code's in three named ways: a whole-body clearance (`body_clearance`), no orientation hint
(the reference warm-starts the base at pitch pi over the hands-only phase: nodes k1..k2, the whole
angle, position unchanged), and a success check of our own (`[success] inverted_phase`: upside down
at more than half of those nodes). This script solves the 2 x 2 NLPs (clearance on/off x hint
on/off) for each representation, from variants of the task file written to a temporary folder, and
judges each solve with and without the success check (it changes the verdict, not the NLP).
`--friction MU` also sets the ground's friction (the reference's handstand terrain has mu = 0.6,
lietraj's default ground 0.9) and `--task FILE` starts from another task file.

    python bench/handstand_differences.py [--reps se3 quat2] [--friction 0.9] [--task problems/handstand.toml]
    python bench/handstand_differences.py --task problems/handstand.toml --as-is --reps se3 quat1 quat2 quat3 rpy

Per run: iterations, converged, the share of nodes k1..k2 with the base upside down (R_zz < 0), the
lowest joint origin over all nodes (its joint and height; the pelvis is `root_joint`), the lowest
head joint, the verifier's verdict (`lietraj.verify`, its failed checks) and the verdict with and
without the success check (done / task not done / verification failed / not converged, as
`lietraj solve` words them). Study settings (`lietraj.nlp.STUDY_OPTIONS`), one solve at a time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from lietraj.nlp import STUDY_OPTIONS
from lietraj.nlp import solve
from lietraj.run import run_task
from lietraj.transcription import Transcription
from lietraj.verify import verify
from lietraj.warmstart import initial_guess
from lietraj.tasks import load_problem, task_path
from lietraj.verify.outcome import task_outcome
from reference_trajectory import lowest_origins  # this folder's script: the same figures for the reference's plans

HINT = "\n[orientation_hint]\nphase = 2\naxis = [0.0, 1.0, 0.0]\nangle = {angle!r}\nramp = false\n"


def reference_robot(trajectory: Path) -> str:
    """A [robot] table for the reference's own robot, read from a trajectory file that
    bench/reference_trajectory.py wrote: its URDF, its contact frames (grouped by side: the feet's
    sole corners, the grippers) and its start pose as the stance (start, target and the cost's posture)."""
    record = json.loads(Path(trajectory).read_text())
    groups: dict[str, list[str]] = {}
    for name in record["contact_names"]:
        side = "left" if "left" in name else "right"
        groups.setdefault(f"{side}_hand" if "gripper" in name or "hand" in name else f"{side}_foot", []).append(name)
    points = "\n".join(f"{group} = [" + ", ".join(f'{{ frame = "{n}_point", parent = "{n}" }}' for n in names) + "]"
                       for group, names in groups.items())
    return (f'\n[robot]\nname = "{record["robot"]}"\nurdf = "{record["robot_urdf"]}"\n'
            f'stance = {json.dumps(record["start_q"])}\nground_groups = ["left_foot", "right_foot"]\n'
            f"\n[robot.contacts]\n{points}\n")


def reference_stance(trajectory: Path) -> str:
    """A [robot] table for lietraj's Talos (example-robot-data's model, its contact points) standing in the
    reference's stance: the start pose of the reference's trajectory file, joint by joint (the gripper
    joints, which the reference's model does not have, at 0)."""
    from lietraj.robots import load_robot, urdf_model

    record = json.loads(Path(trajectory).read_text())
    ours, theirs = load_robot("talos"), urdf_model(record["robot_urdf"])
    start, stance = np.asarray(record["start_q"]), np.zeros(ours.model.nq)
    stance[:7] = start[:7]
    for j in range(2, ours.model.njoints):
        name = ours.model.names[j]
        if theirs.existJointName(name):
            stance[ours.model.joints[j].idx_q] = start[theirs.joints[theirs.getJointId(name)].idx_q]
    spec = ours.spec
    points = "\n".join(f"{group} = [" + ", ".join(f'{{ frame = "{n}", parent = "{parent}", offset = {json.dumps(offset)} }}'
                                                   for n, parent, offset in members) + "]"
                       for group, members in spec["contact_groups"].items())
    return (f'\n[robot]\nname = "talos-reference-stance"\nurdf = "{spec["urdf_path"]}"\npackage_dir = "{spec["package_dir"]}"\n'
            f'locked_joints = {json.dumps(spec["locked_joints"])}\nstance = {json.dumps(stance.tolist())}\n'
            f'ground_groups = {json.dumps(spec["ground_groups"])}\n\n[robot.contacts]\n{points}\n')


def variant(text: str, clearance: bool, hint: bool, friction: float | None, robot: str | None = None) -> str:
    """The task file's text with body_clearance set, the hint added or removed, the friction set, and
    (``robot``, a [robot] table) the robot replaced."""
    text = re.sub(r"(?m)^body_clearance = .*\n", "", text)
    text = re.sub(r"(?ms)^\[orientation_hint\]\n(?:(?!\[).*\n)*", "", text)
    head, sep, tail = text.partition("\n[[phases]]")
    head += f"\nbody_clearance = {'true' if clearance else 'false'}\n"
    if friction is not None:
        if "[terrain]" in text:
            raise ValueError("--friction: the task file has a [terrain] table already")
        tail += f"\n[terrain]\nfriction = {friction!r}\n"
    if hint:
        tail += HINT.format(angle=math.pi)
    if robot is not None:
        head = re.sub(r'(?m)^robot = .*\n', "", head)
        tail += robot
    return head + sep + tail


WARM_STARTS = ("file", "reference", "reference-positions", "reference-forces")


def reference_guess(problem, transcription, which: str) -> np.ndarray:
    """lietraj's warm start with the reference's contact variables (its set_initial_pose, read from its code):
    every contact position (0, 0, 0) (it leaves them at zero), and/or each force m g / n along the
    contact frame's own z axis at the node's warm-start pose (its force variables are in the frame's
    axes), where lietraj puts the start stance's points on the ground and the forces along the world's z."""
    layout = transcription.layout
    z = initial_guess(layout)
    if which == "file":
        return z
    model = problem.robot.model
    data = model.createData()
    bases = problem.representation.configs(z[layout.base_idx])
    for k in range(problem.n_nodes):
        q = np.concatenate([bases[k], z[layout.joint_idx[k]]])
        pin.framesForwardKinematics(model, data, q)
        for j, index in layout.force_idx[k].items():
            if which in ("reference", "reference-forces"):
                z[index] = data.oMf[layout.frame_ids[j]].rotation @ np.array([0.0, 0.0, problem.weight / len(layout.force_idx[k])])
            if which in ("reference", "reference-positions"):
                z[layout.pos_idx[k][j]] = 0.0
    return z


def verdict(converged: bool, done: bool, verified: bool) -> str:
    return "not converged" if not converged else "task not done" if not done else "done" if verified else "verification failed"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", nargs="+", default=["se3", "quat2"])
    parser.add_argument("--friction", type=float, default=None, help="the ground's mu (default: the task file's)")
    parser.add_argument("--task", default="handstand")
    parser.add_argument("--reference-robot", type=Path, default=None, metavar="TRAJECTORY",
                        help="plan with the reference's own robot and stance, read from its trajectory file (bench/reference_trajectory.py)")
    parser.add_argument("--reference-stance", type=Path, default=None, metavar="TRAJECTORY",
                        help="plan with lietraj's Talos standing in the reference's stance, read from its trajectory file")
    parser.add_argument("--warm-start", choices=WARM_STARTS, default="file",
                        help="the contact variables' warm start: the task file's (warm_start_contacts), or the reference's (positions, forces or both) put in by this script")
    parser.add_argument("--as-is", action="store_true", help="solve the task file as it is (its own clearance, hint, friction, warm start)")
    parser.add_argument("--only", nargs="*", default=None, help="a subset of clearance/hint cells, as on-off, off-on, ...")
    args = parser.parse_args()
    text = task_path(args.task).read_text()
    robot = None if args.reference_robot is None else reference_robot(args.reference_robot)
    if args.reference_stance is not None:
        robot = reference_stance(args.reference_stance)
    friction = "the task file's" if args.friction is None else args.friction
    source = ("the task file's" if args.reference_robot is None else f"the reference's ({args.reference_robot})") \
        if args.reference_stance is None else f"lietraj's, in the reference's stance ({args.reference_stance})"
    print(f"task {args.task}, robot {source}, friction {friction}, warm start {args.warm_start}, study settings; inverted = share of nodes k1..k2 upside down")
    print(f"{'repr.':<6} {'clear.':<6} {'hint':<5} {'iter.':>5} {'conv.':>5} {'inverted':>8} {'lowest joint origin':<28} "
          f"{'pelvis z':>8} {'head z':>7} {'verified':<40} {'with check':<20} {'without check':<20} {'wall s':>6}")
    with tempfile.TemporaryDirectory() as folder:
        for rep in args.reps:
            for clearance in (True, False):
                for hint in (False, True):
                    cell = f"{'on' if clearance else 'off'}-{'on' if hint else 'off'}"
                    if args.only is not None and cell not in args.only:
                        continue
                    if args.as_is:  # the task file itself, once
                        if cell != "on-off":
                            continue
                        path, problem = task_path(args.task), load_problem(args.task, rep)
                        clearance, hint = bool(problem.clearance_points), problem.orientation_hint is not None
                    else:
                        path = Path(folder) / f"handstand-{cell}.toml"
                        path.write_text(variant(text, clearance, hint, args.friction, robot))
                    t0 = time.perf_counter()
                    problem = load_problem(path, rep)
                    if args.warm_start == "file":
                        r = run_task(path, rep, defaults=STUDY_OPTIONS, stop="converged")
                    else:
                        transcription = Transcription(problem)
                        guess = reference_guess(problem, transcription, args.warm_start)
                        r = solve(problem, guess, transcription=transcription, defaults=STUDY_OPTIONS, stop="converged")
                        r.verify = verify(r, problem.robot)
                    wall = time.perf_counter() - t0
                    done_without = task_outcome(r, dataclasses.replace(problem, inverted_nodes=None))[0]
                    low = lowest_origins(problem.robot.model, r.q)
                    joint, z = low["lowest_joint_origin"]["joint"], low["lowest_joint_origin"]["z_m"]
                    pelvis, head = low["lowest_base_z_m"], low["lowest_head_joint_z_m"]
                    passed = r.verify["passed"]
                    checks = "yes" if passed else "no: " + ",".join(r.verify["failed"])
                    inverted = "-" if r.inverted_fraction is None else f"{r.inverted_fraction:.0%}"
                    print(f"{rep:<6} {'on' if clearance else 'off':<6} {'on' if hint else 'off':<5} {r.iterations:>5} "
                          f"{'yes' if r.converged else 'no':>5} {inverted:>8} {joint + f' {z:+.3f} m':<28} {pelvis:+8.3f} {head:+7.3f} "
                          f"{checks[:40]:<40} {verdict(r.converged, r.task_done, passed):<20} "
                          f"{verdict(r.converged, done_without, passed):<20} {wall:6.0f}", flush=True)
                    if not passed and len(checks) > 40:
                        print(f"{'':<6} failed: {', '.join(r.verify['failed'])}", flush=True)


if __name__ == "__main__":
    main()
