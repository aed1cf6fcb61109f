"""One task solved end to end: load, warm start (with optional noise), solve, judge, verify."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from .nlp import Iteration, solve
from .result import Result
from .tasks import load_problem
from .transcription import Transcription
from .verify import task_outcome, verify
from .warmstart import initial_guess

SUMMARY_KEYS = (
    "task", "robot", "representation", "status", "message", "converged", "task_done", "interrupted",
    "iterations", "obj_evals", "grad_evals", "con_evals", "jac_evals", "cost", "constraint_violation",
    "wall_time_s", "callback_time_s", "n_nodes", "n_variables", "n_constraints", "jac_nnz", "flip_angle_rad",
    "inverted_fraction",
)


def run_task(
    task: str | Path,
    representation: str = "se3",
    *,
    sigma: float = 0.0,
    seed: int | None = None,
    on_iteration: Callable[[Iteration], None] | None = None,
    **ipopt_options: Any,
) -> Result:
    """Solve a study task (or task file) and fill ``task_done``, ``flip_angle_rad``, ``inverted_fraction`` and ``verify``.

    ``sigma`` and ``seed`` add N(0, sigma^2) noise to the warm start, the same
    vector for the same seed.
    """
    if sigma < 0:
        raise ValueError(f"sigma must be >= 0, got {sigma}")
    problem = load_problem(task, representation)
    transcription = Transcription(problem)
    warm_start = initial_guess(transcription.layout, sigma=sigma, seed=seed)
    result = solve(problem, warm_start, transcription=transcription, on_iteration=on_iteration, **ipopt_options)
    result.options.update(sigma=sigma, seed=seed)
    result.task_done, result.flip_angle_rad, result.inverted_fraction = task_outcome(result, problem)
    result.verify = verify(result, problem.robot)
    return result


def summary(result: Result) -> dict[str, Any]:
    """Every summary figure of a run, JSON-ready (keys :data:`SUMMARY_KEYS` plus ``verify`` and ``sigma``/``seed``)."""
    out = {key: getattr(result, key) for key in SUMMARY_KEYS}
    out["sigma"] = result.options.get("sigma", 0.0)
    out["seed"] = result.options.get("seed")
    out["verify"] = dict(result.verify)
    return out
