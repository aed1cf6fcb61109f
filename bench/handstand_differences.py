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
from lietraj.run import run_task
from lietraj.tasks import load_problem, task_path
from lietraj.verify.outcome import task_outcome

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


def lowest(model: pin.Model, q: np.ndarray) -> tuple[str, float, float, float]:
    """(lowest joint origin's joint, its z; the pelvis's lowest z; the head joints' lowest z) over all nodes."""
    data = model.createData()
    z = np.zeros((len(q), model.njoints - 1))
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        z[k] = [data.oMi[j].translation[2] for j in range(1, model.njoints)]
    names = list(model.names)[1:]
    j = int(np.argmin(z.min(axis=0)))
    head = [i for i, n in enumerate(names) if n.startswith("head")]
    return names[j], float(z[:, j].min()), float(z[:, 0].min()), float(z[:, head].min())


def verdict(converged: bool, done: bool, verified: bool) -> str:
    return "not converged" if not converged else "task not done" if not done else "done" if verified else "verification failed"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", nargs="+", default=["se3", "quat2"])
    parser.add_argument("--friction", type=float, default=None, help="the ground's mu (default: the task file's)")
    parser.add_argument("--task", default="handstand")
    parser.add_argument("--reference-robot", type=Path, default=None, metavar="TRAJECTORY",
                        help="plan with the reference's own robot and stance, read from its trajectory file (bench/reference_trajectory.py)")
    parser.add_argument("--only", nargs="*", default=None, help="a subset of clearance/hint cells, as on-off, off-on, ...")
    args = parser.parse_args()
    text = task_path(args.task).read_text()
    robot = None if args.reference_robot is None else reference_robot(args.reference_robot)
    friction = "the task file's" if args.friction is None else args.friction
    source = "the task file's" if args.reference_robot is None else f"the reference's ({args.reference_robot})"
    print(f"task {args.task}, robot {source}, friction {friction}, study settings; inverted = share of nodes k1..k2 upside down")
    print(f"{'repr.':<6} {'clear.':<6} {'hint':<5} {'iter.':>5} {'conv.':>5} {'inverted':>8} {'lowest joint origin':<28} "
          f"{'pelvis z':>8} {'head z':>7} {'verified':<40} {'with check':<20} {'without check':<20} {'wall s':>6}")
    with tempfile.TemporaryDirectory() as folder:
        for rep in args.reps:
            for clearance in (True, False):
                for hint in (False, True):
                    cell = f"{'on' if clearance else 'off'}-{'on' if hint else 'off'}"
                    if args.only is not None and cell not in args.only:
                        continue
                    path = Path(folder) / f"handstand-{cell}.toml"
                    path.write_text(variant(text, clearance, hint, args.friction, robot))
                    t0 = time.perf_counter()
                    r = run_task(path, rep, defaults=STUDY_OPTIONS)
                    wall = time.perf_counter() - t0
                    problem = load_problem(path, rep)
                    done_without = task_outcome(r, dataclasses.replace(problem, inverted_nodes=None))[0]
                    joint, z, pelvis, head = lowest(problem.robot.model, r.q)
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
