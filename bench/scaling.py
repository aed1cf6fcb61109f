"""How the cost grows with the horizon: big-jump (se3) with its stance phases stretched.

    pip install . && python bench/scaling.py [--nodes 50 100 200 400] [--max-iter 15] [--repr se3] [--fast]

For each horizon, solves for a fixed number of Ipopt iterations (time per
iteration does not need convergence) and prints the time per Ipopt iteration
(all of it, and Ipopt's own share) and per Jacobian evaluation (median of 15,
after the constraints at the same point, as in a solve), then the fitted
exponent b of time ~ N^b (least squares in log-log). Linear is b = 1.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from lietraj import Phase, build_problem, load_robot, solve
from lietraj.nlp import FAST_OPTIONS, STUDY_OPTIONS
from lietraj.tasks import read_task
from lietraj.transcription import Transcription
from lietraj.warmstart import initial_guess


def stretched_big_jump(nodes: int, representation: str):
    """big-jump with the flight as in the study and both stance phases lengthened to give ``nodes`` nodes."""
    spec = read_task("big-jump")
    flight = spec.phases[1]
    flight_intervals = round(flight.duration / spec.h)
    stance = (nodes - 1 - flight_intervals) / 2 * spec.h
    phases = [Phase(spec.phases[0].contacts, stance), flight, Phase(spec.phases[2].contacts, stance)]
    return build_problem(load_robot(spec.robot), representation, spec.h, phases, spec.target_displacement,
                         name=f"big-jump-N{nodes}", force_rate=spec.force_rate)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--nodes", type=int, nargs="+", default=[50, 100, 200, 400])
    parser.add_argument("--max-iter", type=int, default=15)
    parser.add_argument("--repr", default="se3")
    parser.add_argument("--fast", action="store_true", help="use lietraj.nlp.FAST_OPTIONS instead of the study's")
    args = parser.parse_args()
    options = FAST_OPTIONS if args.fast else STUDY_OPTIONS
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()}, {args.repr}, {args.max_iter} Ipopt iterations each, "
          f"{'fast' if args.fast else 'study'} options")
    print(f"{'N':>5} {'vars':>7} {'nnz':>8} | {'s/iter':>7} {'ipopt s/iter':>12} | {'jac ms':>7}")
    rows = []
    for nodes in args.nodes:
        problem = stretched_big_jump(nodes, args.repr)
        t = Transcription(problem)
        pattern = t.pattern
        z = initial_guess(t.layout, sigma=1e-3, seed=0)
        t.constraints(z, np.zeros(t.n_constraints))  # as in a solve: the Jacobian follows the constraints
        jac_times = []
        for _ in range(15):
            tic = time.perf_counter()
            t.jacobian(z)
            jac_times.append(time.perf_counter() - tic)
        result = solve(problem, transcription=t, **{**options, "max_iter": args.max_iter})
        iterations = max(1, result.iterations)
        per_iter = result.wall_time_s / iterations
        ipopt_per_iter = (result.wall_time_s - result.callback_time_s) / iterations
        rows.append((problem.n_nodes, per_iter, ipopt_per_iter, float(np.median(jac_times))))
        print(f"{problem.n_nodes:5d} {t.n_variables:7d} {pattern.nnz:8d} | {per_iter:7.3f} {ipopt_per_iter:12.3f} | "
              f"{rows[-1][3] * 1e3:7.2f}", flush=True)
    n = np.log([r[0] for r in rows])
    for label, column in (("time per iteration", 1), ("Ipopt time per iteration", 2), ("Jacobian evaluation", 3)):
        slope = np.polyfit(n, np.log([r[column] for r in rows]), 1)[0]
        print(f"exponent of N, {label}: {slope:.2f}")


if __name__ == "__main__":
    main()
