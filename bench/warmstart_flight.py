"""The warm start's flights, still (the study's) or ballistic: iterations, verdicts and wall time of the flips.

    pip install . && python bench/warmstart_flight.py [--tasks g1-backflip-verified ...]

Each task (se3, its file's formulation, lietraj's DEFAULT_OPTIONS) from each warm start in turn
(``solve(warm_start_flight=...)``, :data:`lietraj.warmstart.WARM_START_FLIGHTS`), one solve at a time: compare the iterations; the wall times only
within one run.
"""

from __future__ import annotations

import argparse
import time

from lietraj import load_problem, solve
from lietraj.warmstart import WARM_START_FLIGHTS

FLIPS = ("go2-sideflip-verified", "solo12-backflip-verified", "g1-backflip-verified")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(FLIPS))
    parser.add_argument("--flights", nargs="+", default=list(WARM_START_FLIGHTS), choices=WARM_START_FLIGHTS)
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/warmstart_flight.py; se3, DEFAULT_OPTIONS")
    print(f"{'task':<26} {'flight':<10} {'conv':>4} {'done':>4} {'verif':>5} {'iter':>4} {'wall s':>7}")
    for task in args.tasks:
        for flight in args.flights:
            r = solve(load_problem(task), warm_start_flight=flight)
            print(f"{task:<26} {flight:<10} {str(r.converged)[0]:>4} {str(r.task_done)[0]:>4} "
                  f"{str(bool(r.verify.get('passed')))[0]:>5} {r.iterations:4d} {r.wall_time_s:7.2f}", flush=True)


if __name__ == "__main__":
    main()
