"""Where a solve's time goes (our callbacks vs Ipopt) and what Ipopt's options buy.

    pip install . && python bench/solver.py [--tasks ...] [--profiles study fast ...]

Solves each task with se3 under each option profile and prints iterations,
wall time, the share spent in lietraj's callbacks, and the per-iteration split.
Profiles: "study" (the paper's settings), "default" (lietraj.nlp.DEFAULT_OPTIONS),
"fast" (lietraj.nlp.FAST_OPTIONS), and single-option variants of the study's
settings to see each one's effect.
"""

from __future__ import annotations

import argparse
import platform
import time

from lietraj.nlp import DEFAULT_OPTIONS, FAST_OPTIONS, STUDY_OPTIONS
from lietraj.run import run_task
from lietraj.tasks import STUDY_TASKS

PROFILES = {
    "study": {},
    "default": DEFAULT_OPTIONS,
    "fast": FAST_OPTIONS,
    "amf": {"mumps_pivot_order": 2},
    "amd": {"mumps_pivot_order": 0},
    "metis": {"mumps_pivot_order": 5},
    "pord": {"mumps_pivot_order": 4},
    "history3": {"limited_memory_max_history": 3},
    "history12": {"limited_memory_max_history": 12},
    "adaptive": {"mu_strategy": "adaptive"},
    "noscaling": {"mumps_scaling": 0, "mumps_permuting_scaling": 0},
    "mem100": {"mumps_mem_percent": 100},
    "pivtol8": {"mumps_pivtol": 1e-8},
    "pivtol10": {"mumps_pivtol": 1e-10},
    "perturb_cd": {"perturb_always_cd": "yes"},
    "extended": {"limited_memory_aug_solver": "extended"},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(STUDY_TASKS))
    parser.add_argument("--profiles", nargs="+", default=["study", "fast"], choices=list(PROFILES))
    parser.add_argument("--repr", default="se3")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()}, representation {args.repr}")
    print(f"{'task':<10} {'profile':<10} {'conv':>4} {'done':>4} {'iter':>4} {'wall s':>7} {'callbacks':>9} | "
          f"{'ours s/it':>9} {'ipopt s/it':>10}")
    for task in args.tasks:
        for name in args.profiles:
            r = run_task(task, args.repr, defaults=STUDY_OPTIONS, stop="converged", **PROFILES[name])
            iterations = max(1, r.iterations)
            print(f"{task:<10} {name:<10} {str(r.converged)[0]:>4} {str(r.task_done)[0]:>4} {r.iterations:4d} "
                  f"{r.wall_time_s:7.2f} {r.callback_time_s / r.wall_time_s:8.0%} | "
                  f"{r.callback_time_s / iterations:9.3f} {(r.wall_time_s - r.callback_time_s) / iterations:10.3f}", flush=True)


if __name__ == "__main__":
    main()
