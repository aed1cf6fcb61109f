"""One task solved end to end: load, warm start (with optional noise), solve, judge, verify."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from .environment import environment
from .nlp import Iteration, judge, solve
from .representations import get_representation, takes_representation
from .result import Result
from .tasks import load_problem
from .transcription import Transcription
from .warmstart import guess_from_trajectory, initial_guess, with_noise

SUMMARY_KEYS = (
    "task", "robot", "representation", "status", "message", "converged", "task_done", "interrupted",
    "iterations", "obj_evals", "grad_evals", "con_evals", "jac_evals", "cost", "constraint_violation",
    "wall_time_s", "callback_time_s", "n_nodes", "n_variables", "n_constraints", "jac_nnz", "flip_angle_rad",
    "inverted_fraction",
)


@takes_representation
def run_task(
    task: str | Path,
    representation: str = "se3",
    *,
    sigma: float = 0.0,
    seed: int | None = None,
    on_iteration: Callable[[Iteration], None] | None = None,
    force_bound: str | None = None,
    dynamics: str | None = None,
    integration: str | None = None,
    contact_rows: str | None = None,
    take_off: str | None = None,
    touch_down: str | None = None,
    warm_start_flight: str | None = None,
    warm_start_contacts: str | None = None,
    stock_limits: bool = False,
    quaternion_sign: str = "hemisphere",
    warm_start: Result | None = None,
    h: float | None = None,
    refine: int = 0,
    free_durations: float | None = None,
    **ipopt_options: Any,
) -> Result:
    """Solve a study task (or task file) and fill ``task_done``, ``flip_angle_rad``, ``inverted_fraction`` and ``verify``.

    ``sigma`` and ``seed`` add N(0, sigma^2) noise to the warm start, the same
    vector for the same seed. The formulation options (kept in ``result.options``):
    ``force_bound`` replaces the task file's form of the force bound, ``dynamics`` its
    form of the node dynamics (:data:`lietraj.problem.DYNAMICS_FORMS`), ``integration`` its scheme between the nodes
    (:data:`lietraj.problem.INTEGRATION_FORMS`), ``contact_rows`` its contact rows (:data:`lietraj.formulation.CONTACT_ROW_FORMS`;
    ``result.options["contact_rows"]`` records the form the NLP had, ``auto`` resolved), ``take_off`` its form of a point's
    take-off (:data:`lietraj.formulation.TAKE_OFF_FORMS`), ``touch_down`` of its touch-down (:data:`lietraj.formulation.TOUCH_DOWN_FORMS`),
    ``warm_start_flight`` its warm start's flights (:data:`lietraj.formulation.WARM_START_FLIGHTS`), ``warm_start_contacts``
    its warm start's contact positions and forces (:data:`lietraj.formulation.WARM_START_CONTACTS`),
    ``stock_limits`` ignores its joint-limit overrides, ``quaternion_sign`` is the
    warm start's (:data:`lietraj.warmstart.QUATERNION_SIGNS`), ``h`` replaces its step
    (:func:`lietraj.tasks.load_problem`), ``free_durations`` makes every phase's duration a decision
    within that fraction of it. The other keyword arguments go to :func:`lietraj.solve`: ``stop`` (how a solve may end,
    :data:`lietraj.nlp.STOP_RULES`; at each level of ``refine``), ``defaults`` and Ipopt's options.

    ``warm_start``, a trajectory of the same robot and duration (e.g. a solution at a coarser step),
    replaces the task's warm start, resampled onto the problem's nodes
    (:func:`lietraj.warmstart.guess_from_trajectory`; its task name is kept in
    ``result.options["warm_start"]``). ``refine`` > 0 refines the grid: the task is solved at its step,
    then ``refine`` times again at half the step before, each from the solution before it; the
    result is the finest solve's (or the first that did not converge), with every level's step,
    iterations and convergence in ``result.options["refinement"]``.
    """
    if sigma < 0:
        raise ValueError(f"sigma must be >= 0, got {sigma}")
    if refine < 0:
        raise ValueError(f"refine must be >= 0, got {refine}")
    formulation = dict(stock_limits=stock_limits, force_bound=force_bound, dynamics=dynamics, integration=integration,
                       contact_rows=contact_rows, take_off=take_off, touch_down=touch_down, warm_start_flight=warm_start_flight,
                       warm_start_contacts=warm_start_contacts,
                       free_durations=free_durations)
    problem = load_problem(task, representation, h=h, **formulation)
    source, levels = warm_start, []
    for level in range(refine + 1):
        if level:
            problem = load_problem(task, representation, h=problem.h / 2, **formulation)
        transcription = Transcription(problem)
        if warm_start is None:
            guess = initial_guess(transcription.layout, sigma=sigma, seed=seed, quaternion_sign=quaternion_sign)
        else:
            guess = with_noise(guess_from_trajectory(transcription.layout, warm_start), 0.0 if level else sigma, seed)
        result = solve(problem, guess, transcription=transcription, on_iteration=on_iteration, verify=False, **ipopt_options)
        levels.append({"h": problem.h, "iterations": result.iterations, "converged": result.converged})
        if not result.converged:
            break
        warm_start = result
    # (the formulation's forms are there already: lietraj.nlp.make_result)
    result.options.update(sigma=sigma, seed=seed, stock_limits=stock_limits, quaternion_sign=quaternion_sign,
                          free_durations=free_durations, warm_start=None if source is None else source.task)
    if refine:
        result.options["refinement"] = levels
    return judge(result, problem)


#: The formulation options of :func:`run_task` a summary records, with the value a run recorded before the
#: option existed (those runs used it).
FORMULATION_DEFAULTS = {"force_bound": "norm", "dynamics": "node", "integration": "euler", "contact_rows": "all", "take_off": "free", "touch_down": "free", "friction_cone": "pyramid",
                        "warm_start_flight": "still",
                        "stock_limits": False,
                        "quaternion_sign": "hemisphere", "free_durations": None}


def summary(result: Result) -> dict[str, Any]:
    """Every summary figure of a run, JSON-ready: keys :data:`SUMMARY_KEYS`, ``verify``, ``sigma``/``seed``,
    the formulation options, the rate bounds ``force_rate`` (N per node step) and ``torque_rate`` (1/s; None: none),
    ``warm_start`` (the trajectory it started from, or None), ``stop`` (how the solve could end: :data:`lietraj.nlp.STOP_RULES`), ``joint_limit_overrides``
    (the keys of the task file's ``[joint_limits]``, joint names or patterns, in its order), ``refinement``
    (the grid's levels, or None), ``phase_durations`` (s), ``environment`` (this machine's CPU, BLAS and versions:
    :func:`lietraj.environment.environment`), and the representation's chart diagnostics: at the solution
    (``diagnostics``), and the worst over the iterations with the iteration that reached it
    (``diagnostics_worst``: name -> [value, iteration]) and at every iteration (``diagnostics_series``)."""
    out = {key: getattr(result, key) for key in SUMMARY_KEYS}
    out["sigma"] = result.options.get("sigma", 0.0)
    out["seed"] = result.options.get("seed")
    for key, default in FORMULATION_DEFAULTS.items():
        out[key] = result.options.get(key, default)
    out["force_rate"], out["torque_rate"] = result.options.get("force_rate"), result.options.get("torque_rate")  # None: unbounded
    out["warm_start"] = result.options.get("warm_start")
    out["stop"] = result.options.get("stop", "converged")  # (a run from before the rule existed waited for Ipopt)
    out["joint_limit_overrides"] = list(result.joint_limits)
    out["refinement"] = result.options.get("refinement")
    out["phase_durations"] = result.phase_durations
    out["verify"] = dict(result.verify)
    out["environment"] = environment()
    out["diagnostics"] = dict(result.final_diagnostics)
    worse = get_representation(result.representation).diagnostic_worse
    out["diagnostics_worst"] = {name: list(pair) for name, pair in result.worst_diagnostics(worse).items()}
    out["diagnostics_series"] = {name: [float(v) for v in values] for name, values in result.diagnostics.items()}
    return out
