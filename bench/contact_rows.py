"""The study's six tasks under both forms of the contact rows: iterations, outcome, cost, wall time.

    pip install . && python bench/contact_rows.py [--tasks walk big-jump ...] [--representation se3]

Each task is solved as the study solves it (its file's formulation, the study's Ipopt settings),
once with ``contact_rows = "all"`` (the paper's, which the study's files pin) and once with
``independent`` (:data:`lietraj.problem.CONTACT_ROW_FORMS`). The
verdict is the verifier's. Compare the iterations; the wall times are this machine's, one run.
"""

from __future__ import annotations

import argparse
import time

from lietraj import solve, verify
from lietraj.nlp import STUDY_OPTIONS
from lietraj.problem import CONTACT_ROW_FORMS
from lietraj.tasks import STUDY_TASKS, load_problem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(STUDY_TASKS), choices=STUDY_TASKS)
    parser.add_argument("--representation", default="se3")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/contact_rows.py --representation {args.representation}; "
          "the study's Ipopt settings")
    print(f"{'task':>10} {'rows':>12} {'constraints':>11} {'iter':>5} {'converged':>9} {'verified':>8} {'cost':>10} {'wall s':>7}")
    for task in args.tasks:
        for form in CONTACT_ROW_FORMS:
            problem = load_problem(task, args.representation).with_formulation(contact_rows=form)
            result = solve(problem, defaults=STUDY_OPTIONS)
            report = verify(result, problem.robot)
            print(f"{task:>10} {form:>12} {result.n_constraints:>11} "
                  f"{result.iterations:5d} {str(result.converged):>9} {str(report['passed']):>8} {result.cost:10.4g} "
                  f"{result.wall_time_s:7.1f}", flush=True)


if __name__ == "__main__":
    main()
