"""Callback cost per task and representation against the Pinocchio floor (issue: fast callbacks).

    pip install . && python bench/profile_all.py [--tasks ...] [--repeats 20] [--dynamics FORM ...] [--json FILE]

Prints, per task and representation, the problem size and the median time of
one constraint and one Jacobian evaluation next to the Pinocchio floor (the same
rigid-body calls in a bare loop, see lietraj/profile.py), with the ratio; with
several --dynamics forms, each problem under each form in turn (the study's tasks
are the paper's node form by default).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

from lietraj.problem import DYNAMICS_FORMS
from lietraj.profile import profile_problem
from lietraj.representations import REPRESENTATIONS
from lietraj.tasks import STUDY_TASKS, load_problem
from lietraj.transcription import Transcription


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(STUDY_TASKS))
    parser.add_argument("--reps", nargs="+", default=list(REPRESENTATIONS))
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--dynamics", nargs="+", default=[None], choices=list(DYNAMICS_FORMS), help="forms of the node dynamics (default: the task file's)")
    parser.add_argument("--json", default=None, help="also write every record to this file")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()} ({platform.processor() or platform.machine()}), "
          f"python {platform.python_version()}")
    print(f"{'task':<10} {'repr':<6} {'dyn.':<7} {'nodes':>5} {'vars':>6} {'cons':>6} {'nnz':>7} | "
          f"{'con ms':>7} {'floor':>6} {'ratio':>5} | {'jac ms':>7} {'floor':>6} {'ratio':>5}")
    everything = []
    for task in args.tasks:
        for rep, dynamics in [(rep, dynamics) for rep in args.reps for dynamics in args.dynamics]:
            problem = load_problem(task, rep, dynamics=dynamics)
            t = Transcription(problem)
            pattern = t.pattern
            records = profile_problem(problem, repeats=args.repeats)
            everything += records
            total = {r["callback"]: r for r in records if r["kind"] == "total"}
            con, jac = total["constraints"], total["jacobian"]
            print(f"{task:<10} {rep:<6} {problem.formulation.dynamics:<7} {problem.n_nodes:5d} {t.n_variables:6d} {t.n_constraints:6d} {pattern.nnz:7d} | "
                  f"{con['time_s'] * 1e3:7.2f} {con['floor_s'] * 1e3:6.2f} {con['ratio']:5.1f} | "
                  f"{jac['time_s'] * 1e3:7.2f} {jac['floor_s'] * 1e3:6.2f} {jac['ratio']:5.1f}", flush=True)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(everything, handle, indent=1)


if __name__ == "__main__":
    main()
