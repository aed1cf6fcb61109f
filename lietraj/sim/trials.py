"""Perturbed trials: a plan run in MuJoCo on a world that is not the plan's (``lietraj simulate --trials N``).

A :class:`~lietraj.sim.perturbation.Perturbation` changes the simulated world, never the plan or the
controller's model: every link's mass scaled, the ground's friction, a push (a change of the base's velocity)
at a time, and a sensing delay (the controller is given the state of ``delay_s`` ago). :func:`random_trial`
draws one trial: each link's mass scaled within +-:data:`MASS_SPREAD`, the friction :data:`TRIAL_FRICTION`, a
:data:`PUSH_SPEED` push in a random horizontal direction at the middle of a random stance, and
:data:`DELAY_S` of delay; :func:`run_trials` runs N of them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..result import Result
from .model import build_model
from .perturbation import Perturbation
from .run import _robot, simulate as run

#: The spread of each link's mass in a trial, a share of it (uniform in 1 -+ it).
MASS_SPREAD = 0.05
#: The ground's friction coefficient in a trial (the plans' is 0.9).
TRIAL_FRICTION = 0.7
#: m/s, the push: a change of the base's horizontal velocity at the middle of a stance.
PUSH_SPEED = 0.2
#: s, the sensing delay in a trial.
DELAY_S = 0.002
#: The share of trials that must execute for ``lietraj simulate --trials`` to exit 0 (18 of 20).
TRIALS_PASS_SHARE = 0.9


def stance_middles(result: Result) -> np.ndarray:
    """s, the middle time of every stretch of nodes with a point in contact (the pushes' times)."""
    times, touching = result.grid.times, np.asarray(result.in_contact, dtype=bool).any(axis=1)
    edges = np.flatnonzero(np.diff(np.r_[0, touching.astype(int), 0]))
    return np.array([0.5 * (times[a] + times[b - 1]) for a, b in zip(edges[::2], edges[1::2])])


def random_trial(result: Result, n_bodies: int, rng: np.random.Generator) -> Perturbation:
    """One trial with every perturbation at once (module docstring), drawn from ``rng``."""
    scale = np.r_[1.0, rng.uniform(1 - MASS_SPREAD, 1 + MASS_SPREAD, n_bodies - 1)]  # the world body has no mass
    middles = stance_middles(result)
    angle = rng.uniform(0, 2 * np.pi)
    push = (float(rng.choice(middles)), (PUSH_SPEED * np.cos(angle), PUSH_SPEED * np.sin(angle), 0.0)) if len(middles) else None
    return Perturbation(scale, TRIAL_FRICTION, push, DELAY_S, label=f"push at {push[0]:.2f} s toward {np.degrees(angle):.0f} deg" if push else "")


def run_trials(result: Result, count: int, seed: int = 0, simulate: Callable | None = None, **options) -> list:
    """``count`` random trials of ``result``'s plan (seeds ``seed``, ``seed + 1``, ...): their reports, each with
    its perturbation (``report.perturbation``). ``options`` go to ``simulate`` (default :func:`~lietraj.sim.simulate`)."""
    if not (isinstance(count, int) and count >= 1):
        raise ValueError(f"the number of trials must be a whole number of at least 1, got {count}")
    simulate = simulate or run
    robot = options.pop("robot", None) or _robot(result)
    n_bodies = build_model(robot).model.nbody
    reports = []
    for i in range(count):
        perturbation = random_trial(result, n_bodies, np.random.default_rng(seed + i))
        reports.append(simulate(result, robot, perturbation=perturbation, **options))
    return reports
