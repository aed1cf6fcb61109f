"""The cyipopt problem object and :func:`solve`: callbacks with counters and timing, Ipopt settings."""

from __future__ import annotations

import dataclasses
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .formulation import check_form
from .problem import Problem
from .representations.lie import UndefinedPose
from .result import Result
from .transcription import Transcription
from .verify import task_outcome
from .verify import verify as verify_trajectory
from .warmstart import guess_from_trajectory, initial_guess

try:
    import cyipopt
except ImportError as error:  # pragma: no cover - depends on the machine
    raise ImportError(
        "lietraj needs cyipopt (Ipopt's Python interface). Install the binary wheel with "
        "`pip install cyipopt-wheels` (Ipopt 3.14 with MUMPS, no system libraries), or "
        "`conda install -c conda-forge cyipopt`, or install a system Ipopt and `pip install cyipopt`."
    ) from error

#: The study's Ipopt settings (docs/study-settings.md): identical for every run.
STUDY_OPTIONS: dict[str, Any] = {
    "tol": 1e-3,
    "max_iter": 200,
    "nlp_scaling_method": "none",
    "hessian_approximation": "limited-memory",
    "linear_solver": "mumps",
}

#: lietraj's default (every solve but the study's, which passes STUDY_OPTIONS): the study's
#: settings with the constraint block always regularised (docs/performance.md, "Cost against
#: the horizon"). A flat foot's four corners, fixed in height and tied from node to node, make
#: the equality Jacobian lose rank 6 per foot and stance node. Under the study's settings each
#: of Ipopt's first iterations then factors twice unregularised (the second time with MUMPS's
#: pivot tolerance raised, up to 0.1 for the rest of the solve) before it regularises; the
#: null pivots are delayed to the root of MUMPS's tree, whose front grows with the horizon.
#: (A pivot tolerance of 1e-8 as well keeps the factor at MUMPS's estimate, but a refined go2
#: hop then no longer converges.)
DEFAULT_OPTIONS: dict[str, Any] = {**STUDY_OPTIONS, "perturb_always_cd": "yes"}

#: The "fast" profile: lietraj's default with MUMPS's AMF ordering fixed. Of the
#: orderings, history lengths and mu strategies benchmarked (docs/performance.md) it is
#: the only one never slower than STUDY_OPTIONS, but it is within the noise of it.
FAST_OPTIONS: dict[str, Any] = {**DEFAULT_OPTIONS, "mumps_pivot_order": 2}

#: Ipopt's return codes that mean a (locally) optimal, feasible point.
CONVERGED_STATUSES = {0, 1}

#: How a solve may end before Ipopt's own test (:func:`solve`'s ``stop``): ``converged`` waits for Ipopt's optimum
#: (the study's runs); ``verified`` also ends at the first iterate that is feasible within Ipopt's ``constr_viol_tol``,
#: does the task and passes the verifier. The posture and acceleration cost only regularises a motion, and on the
#: flips Ipopt takes two thirds of its iterations lowering it after such an iterate (docs/performance.md, "Stop at
#: the first verified iterate").
STOP_RULES = ("converged", "verified")

#: Ipopt's default ``constr_viol_tol``: the constraint violation its own convergence test allows.
IPOPT_CONSTR_VIOL_TOL = 1e-4


class Iteration(dict):
    """One Ipopt iteration as reported to a callback: iteration, objective, inf_pr, inf_du, elapsed_s."""


class TrajectoryNLP:
    """cyipopt's problem interface over a :class:`Transcription`, counting and timing every callback."""

    def __init__(self, transcription: Transcription, on_iteration: Callable[[Iteration], None] | None = None,
                 accept: Callable[[np.ndarray], bool] | None = None):
        """``accept``, if given, is asked about each iterate of Ipopt's regular phase after the first; the first
        iterate it accepts ends the solve and is kept in :attr:`accepted`."""
        self.transcription = transcription
        self.accept = accept
        self.accepted: np.ndarray | None = None
        self.pattern = transcription.pattern
        self.g = np.zeros(transcription.n_constraints)
        self.grad = np.zeros(transcription.n_variables)
        self.counts = dict(obj=0, grad=0, con=0, jac=0)
        self.callback_time = 0.0
        self.iterations = 0
        self.on_iteration = on_iteration
        self.started = time.perf_counter()
        self.stop_requested = False
        self.ipopt: cyipopt.Problem | None = None  # set by solve, to read the iterate in ``intermediate``
        self.diagnostics: dict[str, list[float]] = {name: [] for name in transcription.problem.representation.diagnostic_worse}

    def record_diagnostics(self, z: np.ndarray) -> None:
        """Append the representation's chart diagnostics at z (base coordinates only) to :attr:`diagnostics`."""
        for name, value in self.transcription.problem.representation.diagnostics(z[self.transcription.layout.base_idx]).items():
            self.diagnostics[name].append(value)

    def _timed(self, kind, function, *args):
        """Call and time one callback; an iterate that names no pose is an evaluation error for Ipopt,
        which then shortens its step, instead of an exception that ends the solve."""
        tic = time.perf_counter()
        try:
            return function(*args)
        except UndefinedPose as error:
            raise cyipopt.CyIpoptEvaluationError(str(error)) from None
        finally:
            self.callback_time += time.perf_counter() - tic
            self.counts[kind] += 1

    def objective(self, z):
        return self._timed("obj", self.transcription.cost, z)

    def gradient(self, z):
        return self._timed("grad", self.transcription.cost_gradient, z, self.grad)

    def constraints(self, z):
        return self._timed("con", self.transcription.constraints, z, self.g)

    def jacobianstructure(self):
        return self.pattern.rows, self.pattern.cols

    def jacobian(self, z):
        return self._timed("jac", self.transcription.jacobian, z)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm, regularization_size, alpha_du, alpha_pr, ls_trials):
        self.iterations = iter_count
        if self.ipopt is not None and self.diagnostics:
            self.record_diagnostics(self.ipopt.get_current_iterate()["x"])
        if self.on_iteration is not None:
            self.on_iteration(
                Iteration(iteration=iter_count, objective=obj_value, inf_pr=inf_pr, inf_du=inf_du, elapsed_s=time.perf_counter() - self.started)
            )
        if self.accept is not None and alg_mod == 0 and iter_count > 0:
            z = self.ipopt.get_current_iterate()["x"]
            if self.accept(z):
                self.accepted = np.array(z)
                return False
        return not self.stop_requested


def solve(
    problem: Problem,
    warm_start: np.ndarray | Result | None = None,
    *,
    transcription: Transcription | None = None,
    on_iteration: Callable[[Iteration], None] | None = None,
    print_level: int = 0,
    defaults: dict[str, Any] | None = None,
    verify: bool = True,
    warm_start_flight: str | None = None,
    stop: str = "verified",
    **ipopt_options: Any,
) -> Result:
    """Solve ``problem`` with Ipopt from ``warm_start``: a decision vector, or a trajectory of the same robot
    and duration (a :class:`Result`, resampled onto this problem's nodes by :func:`guess_from_trajectory`, as
    :func:`~lietraj.run_task` takes it), or None (:func:`initial_guess`).

    ``transcription``: the problem's, if the caller has built it already (e.g. for its warm start).
    ``warm_start_flight`` replaces the problem's ``formulation.warm_start_flight`` for :func:`initial_guess`'s
    flights (:data:`~lietraj.formulation.WARM_START_FLIGHTS`); ``result.options`` records the one used.

    ``stop`` (:data:`STOP_RULES`): ``verified`` (the default) ends the solve at the first iterate feasible within
    Ipopt's ``constr_viol_tol`` (1e-4 unless set) that does the task and that the verifier passes, whether or not
    Ipopt has reached its optimum; ``converged`` (the study's) waits for Ipopt's own test. ``result.options["stop"]``
    records it and ``result.options["stopped_verified"]`` whether the solve ended there, ``result.converged`` is true
    at either end, and ``result.message`` says which.

    Ipopt options default to ``defaults``, :data:`DEFAULT_OPTIONS` if None (the study passes
    :data:`STUDY_OPTIONS`), with the problem's own ``max_iter`` (a task file's) over them; keyword arguments
    override both. Ctrl-C stops the solve after the current iteration and returns the last
    iterate with ``interrupted=True``. An Ipopt failure is a Result with its
    status, not an exception; invalid input raises ValueError. The verdicts are filled by
    :func:`judge`: ``task_done``, ``flip_angle_rad``, ``inverted_fraction`` and, unless
    ``verify`` is False, ``verify`` (the verifier's report).
    """
    if "repr" in ipopt_options or "representation" in ipopt_options:
        raise TypeError("solve() takes the problem's representation: give representation= to load_problem or build_problem")
    if transcription is None:
        transcription = Transcription(problem)
    elif transcription.problem is not problem:
        raise ValueError("the transcription given is not of this problem")
    flight = problem.formulation.warm_start_flight if warm_start_flight is None else check_form("warm_start_flight", warm_start_flight)
    if warm_start is None:
        z0 = initial_guess(transcription.layout, flight=flight)
    elif isinstance(warm_start, Result):
        z0 = guess_from_trajectory(transcription.layout, warm_start)
    else:
        z0 = np.array(warm_start, dtype=float)
    if z0.shape != (transcription.n_variables,):
        raise ValueError(f"warm start has shape {z0.shape}; this problem has {transcription.n_variables} variables")
    if not np.all(np.isfinite(z0)):
        raise ValueError(f"warm start has {int(np.sum(~np.isfinite(z0)))} non-finite entries")
    try:
        problem.representation.configs(z0[transcription.layout.base_idx])
    except UndefinedPose as error:
        raise ValueError(f"warm start: a node's base coordinates name no pose ({error})") from None
    if stop not in STOP_RULES:
        raise ValueError(f"stop must be one of {', '.join(STOP_RULES)}, got {stop!r}")
    limit = {} if problem.max_iter is None else {"max_iter": problem.max_iter}
    options = {**(DEFAULT_OPTIONS if defaults is None else defaults), **limit, "print_level": print_level, "sb": "yes", **ipopt_options}
    feasible_within = float(options.get("constr_viol_tol", IPOPT_CONSTR_VIOL_TOL))
    nlp = TrajectoryNLP(transcription, on_iteration)
    if stop == "verified":  # (Ipopt's own inf_pr in the callback is not the violation its convergence test reads)
        nlp.accept = lambda z: verified_iterate(transcription, nlp, z, options, feasible_within)
    low, high = transcription.variable_bounds()
    ipopt = cyipopt.Problem(
        n=transcription.n_variables,
        m=transcription.n_constraints,
        problem_obj=nlp,
        lb=low,
        ub=high,
        cl=transcription.constraint_lower,
        cu=transcription.constraint_upper,
    )
    nlp.ipopt = ipopt
    for key, value in options.items():
        ipopt.add_option(key, value)

    def request_stop(signum, frame):
        nlp.stop_requested = True

    previous_handler = signal.signal(signal.SIGINT, request_stop) if _in_main_thread() else None
    started = time.perf_counter()
    try:
        z, info = ipopt.solve(z0)
    finally:
        if previous_handler is not None:
            signal.signal(signal.SIGINT, previous_handler)
    wall = time.perf_counter() - started
    if nlp.accepted is not None:
        z, info = nlp.accepted, {"status": info["status"], "status_msg": (
            f"Stopped at the first verified iterate (stop = 'verified'): feasible within {feasible_within:g}, the task done, "
            "every check of the verifier passed, before Ipopt's own optimality test")}
    result = make_result(transcription, nlp, z, info, wall, options)
    result.converged |= nlp.accepted is not None
    result.options.update(warm_start_flight=flight, stop=stop, stopped_verified=nlp.accepted is not None)
    return judge(result, problem, verify=verify)


def verified_iterate(transcription: Transcription, nlp: TrajectoryNLP, z: np.ndarray, options: dict, feasible_within: float) -> bool:
    """Whether iterate z ends a ``stop = "verified"`` solve: within ``feasible_within`` of every constraint and bound,
    the task done, and the verifier's every check passed (:func:`judge` on the result z would be)."""
    if constraint_violation(transcription, z) > feasible_within:
        return False
    result = judge(make_result(transcription, nlp, z, {"status": 0, "status_msg": ""}, 0.0, options), transcription.problem)
    return bool(result.task_done and result.verify.get("passed"))


def judge(result: Result, problem: Problem, *, verify: bool = True) -> Result:
    """Fill ``result``'s verdicts and return it: ``task_done``, ``flip_angle_rad`` and ``inverted_fraction``
    (:func:`lietraj.verify.task_outcome`) and, with ``verify``, ``verify`` (:func:`lietraj.verify`)."""
    result.task_done, result.flip_angle_rad, result.inverted_fraction = task_outcome(result, problem)
    if verify:
        result.verify = verify_trajectory(result, problem.robot)
    return result


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def constraint_violation(transcription: Transcription, z: np.ndarray) -> float:
    """Largest violation of a constraint or variable bound at z (unscaled)."""
    g = transcription.constraints(z, np.zeros(transcription.n_constraints))
    low, high = transcription.variable_bounds()
    over = [
        transcription.constraint_lower - g,
        g - transcription.constraint_upper,
        low - z,
        z - high,
    ]
    return float(max(0.0, *(np.max(o) for o in over if o.size)))


def make_result(transcription: Transcription, nlp: TrajectoryNLP, z: np.ndarray, info: dict, wall: float, options: dict) -> Result:
    problem = transcription.problem
    steps = transcription.steps(z)
    status = int(info["status"])
    message = info["status_msg"].decode() if isinstance(info["status_msg"], bytes) else str(info["status_msg"])
    return Result(
        task=problem.name,
        robot=problem.robot.name,
        representation=problem.representation.name,
        status=status,
        message=message,
        converged=status in CONVERGED_STATUSES,
        iterations=nlp.iterations,
        obj_evals=nlp.counts["obj"],
        grad_evals=nlp.counts["grad"],
        con_evals=nlp.counts["con"],
        jac_evals=nlp.counts["jac"],
        cost=float(transcription.cost(z)),
        constraint_violation=constraint_violation(transcription, z),
        wall_time_s=wall,
        callback_time_s=nlp.callback_time,
        n_nodes=problem.n_nodes,
        n_variables=transcription.n_variables,
        n_constraints=transcription.n_constraints,
        jac_nnz=nlp.pattern.nnz,
        times=problem.times if not len(transcription.layout.step_idx) else np.concatenate([[0.0], np.cumsum(steps)]),
        phase_durations=problem.phase_durations(steps).tolist(),
        contact_names=problem.robot.contact_points,
        in_contact=transcription.layout.active[:, : transcription.layout.n_contact_points].copy(),
        decision=np.array(z),
        options={**options, **dataclasses.asdict(problem.formulation), "contact_rows": problem.contact_rows,  # Ipopt's options, the NLP's forms
                 "force_rate": problem.force_rate, "torque_rate": problem.torque_rate,  # and its rate bounds
                 **({} if problem.controller is None else {"controller": problem.controller})},  # the task's controller
        interrupted=nlp.stop_requested,
        joint_limits=dict(problem.robot.joint_limits),
        diagnostics={name: np.array(values) for name, values in nlp.diagnostics.items()},
        final_diagnostics=problem.representation.diagnostics(z[transcription.layout.base_idx]),
        friction_coefficient=problem.mu,
        force_limit=problem.force_limit,
        dynamics=problem.formulation.dynamics,
        integration=problem.formulation.integration,
        start_q=problem.start_q.copy(),
        target_q=problem.target_q.copy(),
        contact_frames=problem.robot.contact_frames(),
        robot_urdf=None if problem.robot.urdf_path is None else str(problem.robot.urdf_path),
        robot_spec=problem.robot.spec,
        terrain=None if problem.terrain.flat else problem.terrain.to_dict(),
        **transcription.trajectory(z),
    )
