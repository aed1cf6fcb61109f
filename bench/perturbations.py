"""Perturbed trials of the plans that execute: the share that still executes, all perturbations at once and each alone.

    pip install . && python bench/perturbations.py [--tasks go2-gap-jump solo12-turn] [--trials 20]

Each task is solved (se3, the file's settings; the walk with ``--dynamics average``), then run in MuJoCo under the
default controller on perturbed worlds (lietraj.sim.trials): ``all`` is ``lietraj simulate --trials N``'s trial
(every link's mass within +-5 %, friction 0.7, a 0.2 m/s push at the middle of a random stance, 2 ms of delay);
``mass`` and ``push`` the same draws with that perturbation alone; ``friction`` and ``delay`` one run each. A cell
is executed / run, and the failures counted over the runs that did not execute.
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

from lietraj import load_problem, solve
from lietraj.robots import robot_of
from lietraj.sim import simulate
from lietraj.sim.model import build_model
from lietraj.sim.perturbation import Perturbation
from lietraj.sim.trials import DELAY_S, TRIAL_FRICTION, random_trial

TASKS = {"go2-gap-jump": {}, "solo12-turn": {}, "g1-hop": {}, "walk": {"dynamics": "average"}, "go2-sideflip-verified": {},
         "g1-backflip-verified": {}}


def kinds(trial: Perturbation) -> dict[str, Perturbation]:
    """The trial, and each of its perturbations alone."""
    return {"all": trial, "mass": Perturbation(mass_scale=trial.mass_scale), "push": Perturbation(push=trial.push)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--trials", type=int, default=20)
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/perturbations.py --tasks {' '.join(args.tasks)} --trials {args.trials}")
    print(f"{'task':<14} {'nominal':<8} {'all':>7} {'mass':>7} {'push':>7} {'friction':>8} {'delay':>6}  failures (all)")
    for task in args.tasks:
        result = solve(load_problem(task, **TASKS[task]))
        nominal = simulate(result)
        n_bodies = build_model(robot_of(result)).model.nbody
        counts: dict[str, list[bool]] = collections.defaultdict(list)
        failures: collections.Counter = collections.Counter()
        for seed in range(args.trials):
            for kind, perturbation in kinds(random_trial(result, n_bodies, np.random.default_rng(seed))).items():
                report = simulate(result, perturbation=perturbation)
                counts[kind].append(report.executed)
                if kind == "all":
                    failures.update(report.failed)
        for kind, perturbation in (("friction", Perturbation(friction=TRIAL_FRICTION)), ("delay", Perturbation(delay_s=DELAY_S))):
            counts[kind].append(simulate(result, perturbation=perturbation).executed)
        cell = lambda kind: f"{sum(counts[kind])}/{len(counts[kind])}"
        print(f"{task:<14} {'yes' if nominal.executed else 'no':<8} {cell('all'):>7} {cell('mass'):>7} {cell('push'):>7} "
              f"{cell('friction'):>8} {cell('delay'):>6}  {dict(failures)}", flush=True)


if __name__ == "__main__":
    main()
