"""The study's six tasks under both forms of the contact rows: iterations, outcome, cost, wall time.

    pip install . && python bench/contact_rows.py [--tasks walk big-jump ...] [--representation se3]
                                                  [--h 0.025 0.0125] [--lietraj-options]

Each task is solved as the study solves it (its file's formulation, the study's Ipopt settings),
once with ``contact_rows = "all"`` (the paper's, which the study's files pin) and once with
``independent`` (:data:`lietraj.problem.CONTACT_ROW_FORMS`). The
verdict is the verifier's. Compare the iterations; the wall times are this machine's, one run.
``--tasks`` takes any task; ``--h`` solves each at these steps instead of its file's (a longer horizon;
``auto``'s threshold, :data:`lietraj.formulation.INDEPENDENT_ROWS_FROM_NODES`, was chosen from these runs);
``--lietraj-options`` uses lietraj's DEFAULT_OPTIONS instead of the study's settings.
"""

from __future__ import annotations

import argparse
import time

from lietraj import solve, verify
from lietraj.nlp import DEFAULT_OPTIONS, STUDY_OPTIONS
from lietraj.tasks import STUDY_TASKS, load_problem


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(STUDY_TASKS))
    parser.add_argument("--representation", default="se3")
    parser.add_argument("--h", type=float, nargs="+", default=[None], help="steps instead of the task file's")
    parser.add_argument("--lietraj-options", action="store_true", help="lietraj's DEFAULT_OPTIONS, not the study's")
    args = parser.parse_args()
    options = DEFAULT_OPTIONS if args.lietraj_options else STUDY_OPTIONS
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/contact_rows.py --representation {args.representation}; "
          f"{'lietraj' if args.lietraj_options else 'the study'}'s Ipopt settings")
    print(f"{'task':>22} {'N':>4} {'rows':>12} {'constraints':>11} {'iter':>5} {'converged':>9} {'verified':>8} {'cost':>10} {'wall s':>7}")
    for task in args.tasks:
        for h in args.h:
            for form in ("all", "independent"):
                problem = load_problem(task, args.representation, h=h).with_formulation(contact_rows=form)
                result = solve(problem, defaults=options, stop="converged")
                report = verify(result, problem.robot)
                print(f"{task:>22} {problem.n_nodes:>4} {form:>12} {result.n_constraints:>11} "
                      f"{result.iterations:5d} {str(result.converged):>9} {str(report['passed']):>8} {result.cost:10.4g} "
                      f"{result.wall_time_s:7.1f}", flush=True)


if __name__ == "__main__":
    main()
