"""The flip matrix: back, front and side flips of the G1, Go2, Solo-12 and ANYmal C, each a short [flip] task.

    pip install . && python bench/flips.py [--robots go2 solo12] [--flips back side] [--seeds 0 1 2] [--simulate]
    python bench/flips.py --reach [--robots ...]  # no solve: each flip's reach check (lietraj.reach)
    python bench/flips.py --no-lead --robots go2 --simulate     # every foot off at once: [flip] lead = false
    python bench/flips.py --lead 0.2 --robots go2 --simulate    # another lead than the default (lietraj.flip.LEAD)

Each flip is written as a task file that states only the task (robot, phases, landing target, flip axis and
turns, and so [flip]'s default lead: the feet the turn lifts leave first; the Solo-12 and ANYmal C through their ``[robot]`` tables, ANYmal's from ``lietraj init``; ``anymal_c_fast``, not
run unless named, is ANYmal C with its joints' speed limit raised to 30 rad/s), then solved
with ``lietraj solve FILE --no-viz --quiet`` (seed 0: the task's warm start, for the G1 ``[flip]``'s turning one; seeds 1 and 2: ``--sigma 1e-3``) and,
with ``--simulate``, run in MuJoCo under the default controller. One line per solve: converged, task done,
verified, executed (or not run), iterations, the solve's wall time and the first failure. The files are kept
in ``--out`` (default runs/flips). Wall times compare only within one run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from lietraj.reach import flip_reach
from lietraj.robot_init import init_task, installed_robot
from lietraj.tasks import load_problem

#: Each flip: the axis, the turns and the landing target's move (m), as a user would state them.
FLIPS = {"back": ("pitch", -1, (-1.0, 0.0)), "front": ("pitch", 1, (1.0, 0.0)), "side": ("roll", -1, (0.0, 1.0))}
#: Each robot: the lines that name it, the stance and flight durations (s), how far a flip lands (m).
SOLO12 = '''[robot]
name = "solo12"
urdf = "package://example-robot-data/robots/solo_description/robots/solo12.urdf"
stance = { srdf = "package://example-robot-data/robots/solo_description/srdf/solo.srdf", state = "standing" }
[robot.contacts]
FL_foot = [{ frame = "FL_contact", parent = "FL_FOOT" }]
FR_foot = [{ frame = "FR_contact", parent = "FR_FOOT" }]
HL_foot = [{ frame = "HL_contact", parent = "HL_FOOT" }]
HR_foot = [{ frame = "HR_contact", parent = "HR_FOOT" }]
[joint_limits]
"*_[HK][AF][AE]" = { effort = 2.7, velocity = 30.0 }
'''
G1_LIMITS = '''[joint_limits]
"*_ankle_*_joint" = { effort = 50.0, velocity = 37.0 }
"waist_roll_joint" = { effort = 50.0, velocity = 37.0 }
"waist_pitch_joint" = { effort = 50.0, velocity = 37.0 }
'''
ANYMAL = "{anymal}"  # ANYmal C's [robot] table (anymal_table)
#: ANYmal C with every joint's speed limit raised from its URDF's 7.5 to 30 rad/s, its torques as they are:
#: whether the speed limit is what stops a flip (docs/verification.md, "The flip matrix").
FAST_JOINTS = '[joint_limits]\n"*" = { velocity = 30.0 }\n'
ANYMAL_FEET = ("LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT")
ROBOTS = {"g1": ('robot = "g1"\n', G1_LIMITS, ("left_foot", "right_foot"), 1.0, 0.4, 0.5),
          "go2": ('robot = "go2"\n', "", ("FL_foot", "FR_foot", "RL_foot", "RR_foot"), 1.0, 0.4, 0.3),
          "solo12": ("", SOLO12, ("FL_foot", "FR_foot", "HL_foot", "HR_foot"), 0.7, 0.4, 0.2),
          "anymal_c": ("", ANYMAL, ANYMAL_FEET, 1.0, 0.4, 0.3),
          "anymal_c_fast": ("", ANYMAL + FAST_JOINTS, ANYMAL_FEET, 1.0, 0.4, 0.3)}


def anymal_table() -> str:
    """ANYmal C's [robot] table, as ``lietraj init --robot anymal_c_simple`` writes it."""
    text = init_task(installed_robot("anymal_c_simple").urdf, Path("anymal_c_simple-hop.toml"), "anymal_c_simple")
    return text[text.index("[robot]"):text.index("[[phases]]")]


def flip_task(robot: str, flip: str, lead: float | bool | None = None) -> str:
    """The task file of one flip; ``lead`` (s): that [flip] lead (the feet the turn lifts leaving first; on the
    G1's flat feet, side by side, each foot's toes or heels for a pitch flip); False: none; None: the default's."""
    name_line, tables, groups, stance, flight, reach = ROBOTS[robot]
    axis, turns, (dx, dy) = FLIPS[flip]
    tables = tables.replace(ANYMAL, anymal_table()) if ANYMAL in tables else tables
    contacts = ", ".join(f'"{g}"' for g in groups)
    lead_line = "" if lead is None else f"lead = {str(lead).lower()}\n"
    phases = "".join(f"[[phases]]\ncontacts = [{c}]\nduration = {d}\n"
                     for c, d in ((contacts, stance), ("", flight), (contacts, stance)))
    return (f'description = "{robot} {flip} flip (bench/flips.py)"\n{name_line}'
            f"target_displacement = [{dx * reach}, {dy * reach}, 0.0]\n{phases}"
            f'[flip]\naxis = "{axis}"\nturns = {turns}\n{lead_line}{tables}')


def run(task: Path, out: Path, seed: int, simulate: bool) -> dict:
    """Solve (and simulate) one task file; the summary's figures that the table reports."""
    command = [sys.executable, "-m", "lietraj.cli", "solve", str(task), "--no-viz", "--quiet", "--out", str(out)]
    if seed:
        command += ["--sigma", "1e-3", "--seed", str(seed)]
    if simulate:
        command.append("--simulate")
    started = time.perf_counter()
    process = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    summary_path = out / "summary.json"
    if not summary_path.exists():
        return {"exit": process.returncode, "error": (process.stderr.strip().splitlines() or ["?"])[-1], "elapsed": elapsed}
    summary = json.loads(summary_path.read_text())
    simulation = summary.get("simulation") or {}
    failed = summary["verify"].get("failed", []) if isinstance(summary.get("verify"), dict) else []
    return {"exit": process.returncode, "converged": summary["converged"], "task_done": summary.get("task_done"),
            "verified": bool(summary["verify"].get("passed")) if isinstance(summary.get("verify"), dict) else False,
            "executed": simulation.get("executed") if simulate else None, "iterations": summary["iterations"],
            "wall": summary["wall_time_s"], "elapsed": elapsed,
            "why": ", ".join(failed) or simulation.get("fall_reason") or simulation.get("error") or ""}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", nargs="+", default=[robot for robot in ROBOTS if robot != "anymal_c_fast"], choices=list(ROBOTS))
    parser.add_argument("--flips", nargs="+", default=list(FLIPS), choices=list(FLIPS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--simulate", action="store_true", help="also run each plan in MuJoCo (lietraj solve --simulate)")
    parser.add_argument("--out", type=Path, default=Path("runs/flips"))
    leads = parser.add_mutually_exclusive_group()
    leads.add_argument("--lead", type=float, help="every flip gets this [flip] lead (s) instead of the default: "
                                                 "the feet the turn lifts leave first, at rest (docs/guide/task-files.md)")
    leads.add_argument("--no-lead", dest="lead", action="store_false", default=None, help="every flip gets [flip] lead = false: all feet off at once")
    parser.add_argument("--reach", action="store_true",
                        help="no solve: each flip's reach check (lietraj.reach.flip_reach): the binding side's needs, the ratio the limits "
                             "give, the same from the joints' speeds alone (no node's impulse), and what binds")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.reach:
        print(f"{'robot':<13} {'flip':<6} {'side':<10} {'vertical N s':>12} {'angular N m s':>13} {'ratio':>6} {'joints':>6}  bound by")
        for robot in args.robots:
            for flip in args.flips:
                task = args.out / f"{robot}-{flip}.toml"
                task.write_text(flip_task(robot, flip, args.lead))
                reach = flip_reach(load_problem(task))
                side, found = min((("take-off", reach.take_off), ("touch-down", reach.touch_down)), key=lambda s: s[1].ratio)
                print(f"{robot:<13} {flip:<6} {side:<10} {found.vertical:12.1f} {found.angular:13.1f} {found.ratio:6.2f} {reach.joints_ratio:6.2f}  {found.binding}", flush=True)
        return
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/flips.py {' '.join(sys.argv[1:])}")
    print(f"{'robot':<9} {'flip':<6} {'seed':>4} {'conv':>4} {'done':>4} {'verif':>5} {'exec':>4} {'iter':>4} {'wall s':>7}  first failure")
    flag = {True: "y", False: "n", None: "-"}
    for robot in args.robots:
        for flip in args.flips:
            task = args.out / f"{robot}-{flip}.toml"
            task.write_text(flip_task(robot, flip, args.lead))
            for seed in args.seeds:
                row = run(task, args.out / f"{robot}-{flip}-seed{seed}", seed, args.simulate)
                if "error" in row:
                    print(f"{robot:<9} {flip:<6} {seed:>4} exit {row['exit']}: {row['error']}", flush=True)
                    continue
                print(f"{robot:<9} {flip:<6} {seed:>4} {flag[row['converged']]:>4} {flag[row['task_done']]:>4} "
                      f"{flag[row['verified']]:>5} {flag[row['executed']]:>4} {row['iterations']:4d} {row['wall']:7.1f}  {row['why']}",
                      flush=True)


if __name__ == "__main__":
    main()
