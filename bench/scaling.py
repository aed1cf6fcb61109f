"""How a solve's cost grows with the horizon: the big jump (se3, average dynamics) at a finer step.

    pip install . && python bench/scaling.py [--h 0.05 0.025 0.0125 0.00625] [--max-iter 10] [--profiles default study pivtol8]
                                             [--contact-rows independent all] [--others]

Under each form of the contact rows in turn (:data:`lietraj.problem.CONTACT_ROW_FORMS`; by default
``independent`` and ``all``, the paper's; lietraj's default ``auto`` is one of them by horizon). ``--others`` then
times the other long horizons the same way: the back-flip at h = 0.0125 (193 nodes), the hopscotch,
and the walk three times as long (12 steps, 6 m).

For each step h (47, 93, 185, 369 nodes), solves for a fixed number of Ipopt
iterations (time per iteration does not need convergence) under each profile of
Ipopt options in turn: ``default`` (:data:`lietraj.nlp.DEFAULT_OPTIONS`), ``study``
(:data:`lietraj.nlp.STUDY_OPTIONS`, the settings before the fix), ``pivtol8`` (the
default with ``mumps_pivtol`` 1e-8: a factor at MUMPS's estimate, but not the
default: a refined go2 hop no longer converges with it). Prints the iterations, seconds per iteration (set-up
included; then "s/it-in", after Ipopt's initialisation, which factors a system once per solve for the
least-squares multipliers), MUMPS factorisations per iteration, the largest factor (INFO(9)), and
the share of the wall time of Ipopt's phases from ``print_timing_statistics``:
initialisation, barrier update (with the adaptive mu's oracle, which makes the
iteration's first factorisation), search direction, line search, convergence
check, and our callbacks (function evaluations); then, of the linear solves,
the back-solves. Last, the cost per iteration against the first row's, and the
fitted exponent b of time ~ N^b (linear is 1).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import tempfile
import time

import numpy as np

from lietraj import Formulation, Target, build_problem, load_robot, solve
from lietraj.nlp import DEFAULT_OPTIONS, STUDY_OPTIONS
from lietraj.problem import CONTACT_ROW_FORMS
from lietraj.tasks import load_problem, read_task
from lietraj.transcription import Transcription

PROFILES = {"default": DEFAULT_OPTIONS, "study": STUDY_OPTIONS, "pivtol8": {**DEFAULT_OPTIONS, "mumps_pivtol": 1e-8}}
PHASES = {"init": "InitializeIterates", "barrier": "UpdateBarrierParameter", "direction": "ComputeSearchDirection",
          "line search": "ComputeAcceptableTrialPoint", "conv.": "CheckConvergence", "callbacks": "Function Evaluations",
          "back-solves": "LinearSystemBackSolve"}


def timed_solve(problem, transcription, options: dict, max_iter: int) -> dict:
    """Solve for ``max_iter`` iterations; the wall time, iterations and Ipopt's phase times and MUMPS's factor sizes."""
    log = os.path.join(tempfile.mkdtemp(), "ipopt.txt")
    result = solve(problem, transcription=transcription, defaults=options, stop="converged", **{"max_iter": max_iter, "output_file": log, "file_print_level": 7,
                               "print_timing_statistics": "yes"})
    text = open(log).read()
    os.remove(log)
    phases = {}
    for name, label in PHASES.items():
        found = re.search(rf"^ ?{label}\.*:.*wall:\s*([\d.]+)\)", text, re.M)
        phases[name] = float(found.group(1)) if found else float("nan")
    sizes = [int(x) for x in re.findall(r"INFO\(9\)\) = (\d+)", text)]
    return dict(iterations=max(1, result.iterations), wall=result.wall_time_s, phases=phases,
                factorizations=text.count("Calling MUMPS-2"), largest=max(sizes) if sizes else 0)


def other_horizons(form: str) -> list[tuple[str, object]]:
    """(label, problem) of the other long horizons, se3, average dynamics, contact rows ``form``."""
    walk = read_task("walk")
    steps = list(walk.phases[1:-1]) + [walk.phases[2]]  # four steps, then the double support between steps
    phases = [walk.phases[0]] + (steps * 3)[:-1] + [walk.phases[-1]]
    long_walk = build_problem(load_robot("talos"), "se3", phases, h=walk.h,
                              target=Target(tuple(3 * x for x in walk.target.displacement)),
                              formulation=Formulation(dynamics="average", contact_rows=form), name="walk x3")
    problems = [("backflip h=0.0125", load_problem("backflip", h=0.0125, dynamics="average")),
                ("hopscotch", load_problem("hopscotch", dynamics="average"))]
    return [(label, problem.with_formulation(contact_rows=form)) for label, problem in problems] + [("walk x3", long_walk)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--h", type=float, nargs="+", default=[0.05, 0.025, 0.0125, 0.00625])
    parser.add_argument("--max-iter", type=int, default=10)
    parser.add_argument("--profiles", nargs="+", default=["default"], choices=list(PROFILES))
    parser.add_argument("--contact-rows", nargs="+", default=["independent", "all"], choices=CONTACT_ROW_FORMS)
    parser.add_argument("--others", action="store_true", help="also the back-flip at h = 0.0125, the hopscotch, the walk x3")
    args = parser.parse_args()
    profiles = [(f"{name}/{form}", PROFILES[name], form) for form in args.contact_rows for name in args.profiles]
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()}: big-jump se3, average dynamics, "
          f"{args.max_iter} Ipopt iterations each; shares of the wall time in %")
    print(f"{'options/rows':>19} {'h or task':>17} {'N':>4} {'vars':>6} {'iter':>4} {'s/iter':>7} {'s/it-in':>7} {'fact/it':>7} {'INFO9 M':>7} | "
          + " ".join(f"{name:>11}" for name in PHASES))
    rows: dict[str, list[tuple[int, float]]] = {name: [] for name, _, _ in profiles}
    for h in args.h:
        for name, options, form in profiles:
            problem = load_problem("big-jump", "se3", h=h, dynamics="average").with_formulation(contact_rows=form)
            rows[name].append((problem.n_nodes, *timed_row(name, f"{h:7.5f}", problem, options, args.max_iter)))
    for name, points in rows.items():
        nodes, *costs = np.array(points).T
        for what, cost in zip(("s / iteration", "s / iteration after Ipopt's initialisation"), costs):
            ratios = ", ".join(f"{int(n)}: {c / cost[0]:.1f}x" for n, c in zip(nodes, cost))
            slope = np.polyfit(np.log(nodes), np.log(cost), 1)[0] if len(points) > 1 else float("nan")
            print(f"# {name}: {what} against N = {int(nodes[0])}: {ratios}; exponent of N {slope:.2f}")
    if args.others:
        print("# the other long horizons (se3, average dynamics)")
        for name, options, form in profiles:
            for label, problem in other_horizons(form):
                timed_row(name, label, problem, options, args.max_iter)


def timed_row(name: str, label: str, problem, options: dict, max_iter: int) -> tuple[float, float]:
    """Solve for ``max_iter`` iterations and print the table's row; the seconds per iteration, set-up
    included and after Ipopt's initialisation (its least-squares multipliers: once per solve)."""
    transcription = Transcription(problem)
    r = timed_solve(problem, transcription, options, max_iter)
    per_iteration = r["wall"] / r["iterations"]
    after_init = (r["wall"] - r["phases"]["init"]) / r["iterations"]
    shares = " ".join(f"{100 * r['phases'][phase] / r['wall']:11.0f}" for phase in PHASES)
    print(f"{name:>19} {label:>17} {problem.n_nodes:4d} {transcription.n_variables:6d} {r['iterations']:4d} "
          f"{per_iteration:7.3f} {after_init:7.3f} {r['factorizations'] / r['iterations']:7.2f} {r['largest'] / 1e6:7.2f} | {shares}",
          flush=True)
    return per_iteration, after_init


if __name__ == "__main__":
    main()
