"""The representations' discretisation drift on the study tasks, and what the verifier says of each run.

For every (task, representation) it reads ``DIR/TASK-REPR.npz`` if present, else solves it
with ``lietraj.run_task`` (the study's settings) and saves it there; then prints one
Markdown table of the drift (``drift_position_m`` / ``drift_rotation_rad``: the base
poses against the exact SE(3) integration of the base twists, largest over a phase)
and one of the verdict (converged, task done, verified, the checks that failed).

    python bench/drift_table.py [--dir bench/runs] [--repr se3 quat1 ...] [--tasks walk ...]

All 30 runs take about 25 minutes on the project's 2-core machine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import lietraj
from lietraj.io import save_result
from lietraj.representations import REPRESENTATIONS
from lietraj.tasks import STUDY_TASKS, load_problem
from lietraj.verify import task_outcome, verify


def result_of(task: str, representation: str, folder: Path) -> lietraj.Result:
    path = folder / f"{task}-{representation}.npz"
    if path.is_file():
        result = lietraj.load_result(path)
        problem = load_problem(task, representation)
        result.task_done, result.flip_angle_rad, result.inverted_fraction = task_outcome(result, problem)
        result.verify = verify(result, problem.robot)
        return result
    result = lietraj.run_task(task, representation)
    folder.mkdir(parents=True, exist_ok=True)
    save_result(result, path)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=Path("bench/runs"))
    parser.add_argument("--repr", nargs="+", default=list(REPRESENTATIONS), choices=list(REPRESENTATIONS))
    parser.add_argument("--tasks", nargs="+", default=list(STUDY_TASKS), choices=list(STUDY_TASKS))
    args = parser.parse_args(argv)
    runs = {}
    for representation in args.repr:
        for task in args.tasks:
            runs[task, representation] = result = result_of(task, representation, args.dir)
            print(f"{task} {representation}: converged {result.converged}, done {result.task_done}, "
                  f"verified {result.verify['passed']}", file=sys.stderr, flush=True)
    print("Drift (position mm / rotation mrad, largest over a phase):\n")
    print("| task | " + " | ".join(args.repr) + " |")
    print("|---|" + "---:|" * len(args.repr))
    for task in args.tasks:
        cells = []
        for representation in args.repr:
            result = runs[task, representation]
            report = result.verify
            cell = f"{1e3 * report['drift_position_m']:.2g} / {1e3 * report['drift_rotation_rad']:.2g}"
            cells.append(cell if result.converged else f"({cell}, not converged)")
        print(f"| {task} | " + " | ".join(cells) + " |")
    print("\nVerdict (converged, task done, verified; failed checks):\n")
    print("| task | representation | converged | done | verified | failed |")
    print("|---|---|---|---|---|---|")
    for (task, representation), result in runs.items():
        report = result.verify
        print(f"| {task} | {representation} | {result.converged} | {result.task_done} | {report['passed']} | "
              f"{', '.join(report['failed']) or '-'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
