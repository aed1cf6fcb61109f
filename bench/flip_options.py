"""Ipopt option candidates on the verified flips: iterations (deterministic), wall time, verdicts.

    pip install . && python bench/flip_options.py [--tasks ...] [--profiles default history12 ...] [--flight ballistic]

Solves each task (se3, its file's formulation) under lietraj's DEFAULT_OPTIONS plus each profile's
options, one solve at a time, profile after profile for a task, so that the wall times of one task
are measured back to back. Iterations are the figure to compare; wall times only within one run.
``--flight`` sets the warm start's flights (``solve(warm_start_flight=...)``; default: the task file's).
"""

from __future__ import annotations

import argparse
import platform
import time

from lietraj import load_problem, solve
from lietraj.warmstart import WARM_START_FLIGHTS

FLIPS = ("g1-backflip-verified", "go2-sideflip-verified", "solo12-backflip-verified")

PROFILES = {
    "default": {},
    "history8": {"limited_memory_max_history": 8},
    "history10": {"limited_memory_max_history": 10},
    "history12": {"limited_memory_max_history": 12},
    "history20": {"limited_memory_max_history": 20},
    "init_scalar2": {"limited_memory_initialization": "scalar2"},
    "init_constant": {"limited_memory_initialization": "constant"},
    "adaptive": {"mu_strategy": "adaptive"},
    "adaptive_probing": {"mu_strategy": "adaptive", "mu_oracle": "probing"},
    "adaptive_loqo": {"mu_strategy": "adaptive", "mu_oracle": "loqo"},
    "mu_init_1e-2": {"mu_init": 1e-2},
    "mu_init_1e-3": {"mu_init": 1e-3},
    "gradient_scaling": {"nlp_scaling_method": "gradient-based"},
    "bound_push_1e-4": {"bound_push": 1e-4, "bound_frac": 1e-4},
    "sr1": {"limited_memory_update_type": "sr1"},
    "nonlinear_space": {"hessian_approximation_space": "nonlinear-variables"},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(FLIPS))
    parser.add_argument("--profiles", nargs="+", default=["default", "history12"], choices=list(PROFILES))
    parser.add_argument("--repr", default="se3")
    parser.add_argument("--flight", choices=WARM_START_FLIGHTS)
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()}, representation {args.repr}, DEFAULT_OPTIONS + profile, "
          f"flights {args.flight or 'still'}")
    print(f"{'task':<26} {'profile':<18} {'conv':>4} {'done':>4} {'verif':>5} {'iter':>4} {'wall s':>7} {'x default':>9}")
    for task in args.tasks:
        base = None
        for name in args.profiles:
            r = solve(load_problem(task, args.repr), warm_start_flight=args.flight, **PROFILES[name])
            base = r.wall_time_s if base is None else base
            verified = bool(r.verify.get("passed"))
            print(f"{task:<26} {name:<18} {str(r.converged)[0]:>4} {str(r.task_done)[0]:>4} {str(verified)[0]:>5} "
                  f"{r.iterations:4d} {r.wall_time_s:7.2f} {r.wall_time_s / base:9.2f}", flush=True)


if __name__ == "__main__":
    main()
