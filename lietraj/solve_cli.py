"""``lietraj solve``: its arguments, the solve with its outputs, and its exit code."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .formulation import CONTACT_ROW_FORMS, TAKE_OFF_FORMS, TOUCH_DOWN_FORMS, WARM_START_CONTACTS, WARM_START_FLIGHTS
from .nlp import STOP_RULES
from .problem import DYNAMICS_FORMS, FORCE_BOUND_FORMS, INTEGRATION_FORMS
from .representations import REPRESENTATIONS
from .verdicts import EXIT_CODES, SOLVE_EXITS, exit_codes_help, format_summary, has_flight, verdict_line


def add_solve_parser(commands: argparse._SubParsersAction) -> None:
    """Add ``solve`` and its arguments to the lietraj command's sub-commands."""
    solve = commands.add_parser("solve", help="solve a task and write its outputs", epilog=exit_codes_help(SOLVE_EXITS),
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                description="Solve a task, write result.npz, summary.json, motion.html and plots.png "
                                            "to the output folder, and print the summary and the verifier's report.")
    solve.add_argument("task", help="a task's name (see: lietraj tasks) or a .toml task file")
    solve.add_argument("--repr", default="se3", choices=list(REPRESENTATIONS), help="floating-base representation")
    solve.add_argument("--sigma", type=float, default=0.0, help="std. dev. of Gaussian noise added to the warm start")
    solve.add_argument("--seed", type=int, default=0, help="seed of the warm-start noise")
    solve.add_argument("--h", type=float, default=None, metavar="STEP",
                       help="node step in s instead of the task file's; a phase's own step scales with it "
                            "(the force-rate bound keeps its value per second)")
    solve.add_argument("--refine", type=int, default=0, metavar="N",
                       help="solve at the step, then N times at half the steps before (every phase's), each from the solution before it")
    solve.add_argument("--warm-start", type=Path, default=None, metavar="TRAJECTORY",
                       help="start from this trajectory (a result .npz, or the CSV / JSON layout) of the same robot and duration, "
                            "resampled onto the task's nodes: e.g. the solution at a coarser step")
    solve.add_argument("--max-iter", type=int, default=None, help="Ipopt iteration limit (study: 200)")
    solve.add_argument("--out", type=Path, default=None, help="output folder (default runs/TASK-REPR)")
    solve.add_argument("--no-viz", action="store_true", help="skip motion.html and plots.png")
    solve.add_argument("--fast", action="store_true", help="Ipopt's fast profile (lietraj.nlp.FAST_OPTIONS) instead of lietraj's default (DEFAULT_OPTIONS)")
    solve.add_argument("--quiet", action="store_true", help="no per-iteration lines")
    solve.add_argument("--stop", default="verified", choices=list(STOP_RULES),
                       help="end at the first iterate that is feasible, does the task and passes the verifier (verified, the "
                            "default), or only at Ipopt's optimum (converged, the study's)")
    # the formulation's forms, each replacing the task file's (lietraj.formulation.FORMS)
    for flag, choices, text in (
        ("--force-bound", FORCE_BOUND_FORMS,
             "form of the force-bound rows (default: the task file's, else norm, the paper's)"),
        ("--dynamics", DYNAMICS_FORMS,
             "node dynamics: node (velocity terms at v_k, the paper's) or average (of v_k and v_k+1; "
             "physically consistent across impacts and fast turns) (default: the task file's, else average)"),
        ("--integration", INTEGRATION_FORMS,
             "scheme between the nodes: euler (semi-implicit, the paper's) or trapezoid (second order, "
             "velocities at the nodes; needs --dynamics node) (default: the task file's, else euler)"),
        ("--contact-rows", CONTACT_ROW_FORMS,
             "contact rows of a group of points on one body: all (every point's, the paper's), independent "
             "(only as many as its placement has) or auto (all below 100 nodes) (default: the task file's, else auto)"),
        ("--take-off", TAKE_OFF_FORMS,
             "a contact point's take-off: free (anywhere above the ground at its first node off it, the paper's) or "
             "on_ground (within 1 mm of it there) or at_rest (on it, not slid: it leaves at rest, as a rigid contact does) "
             "(default: the task file's, else free)"),
        ("--touch-down", TOUCH_DOWN_FORMS,
             "a contact point's touch-down: free (from anywhere above the ground at its last node before it, the "
             "paper's) or at_rest (already where it lands there: no impact) or slow (at most 1 m/s down and across over "
             "its last interval in the air) (default: the task file's, else free)"),
        ("--warm-start-flight", WARM_START_FLIGHTS,
             "the warm start's flights: still (the base at the stance's pose, v = 0), turning (at the orientation hint's "
             "rate) or ballistic (also on a free fall's parabola) (default: the task file's, else still)"),
        ("--warm-start-contacts", WARM_START_CONTACTS,
             "the warm start's contacts: stance (each point where the start stance puts it, m g / n along the "
             "world's z) or frame (at the origin, along each contact frame's z: the paper's reference code's) "
             "(default: the task file's, else stance)"),
    ):
        solve.add_argument(flag, default=None, choices=list(choices), help=text)
    solve.add_argument("--no-reach-check", action="store_true",
                       help="solve a [flip] task even if the reach check (lietraj.reach, about a second) finds its take-off or "
                            "touch-down beyond the joint speed and contact force limits (exit 2 otherwise)")
    solve.add_argument("--stock-limits", action="store_true", help="ignore the task file's [joint_limits]: the URDF's limits as they are")
    solve.add_argument("--free-durations", type=float, default=None, metavar="F",
                       help="make every phase's duration a decision within +-F of the task file's (a fraction, e.g. 0.3), at the same node count")
    solve.add_argument("--simulate", action="store_true",
                       help="then run the plan in MuJoCo (lietraj simulate's defaults): its figures go into summary.json, "
                            "its plot to sim.png, the simulated robot into motion.html as a ghost; exit 5 if it is not executed")
    solve.add_argument("--ipopt", action="append", default=[], metavar="KEY=VALUE", help="an Ipopt option (repeatable), checked before the solve")


def run_solve(args: argparse.Namespace) -> int:
    """Run ``lietraj solve``: solve, write the outputs, print the summary and the verdict; the exit code."""
    from .io import atomic_write, save_result
    from .nlp import FAST_OPTIONS
    from .preflight import check_boundaries, check_ipopt_options, check_output_dir, parse_ipopt_option, replace_into
    from .reach import check_reach
    from .run import run_task, summary
    from .tasks import load_problem, read_task

    out = args.out or Path("runs") / f"{Path(args.task).stem}-{args.repr}"
    options = dict(FAST_OPTIONS) if args.fast else {}
    if args.max_iter is not None:
        if args.max_iter < 1:
            raise ValueError(f"--max-iter must be at least 1, got {args.max_iter}")
        options["max_iter"] = args.max_iter
    options.update(parse_ipopt_option(text) for text in args.ipopt)
    check_ipopt_options(options)
    formulation = dict(stock_limits=args.stock_limits, force_bound=args.force_bound, dynamics=args.dynamics,
                       integration=args.integration, contact_rows=args.contact_rows, take_off=args.take_off,
                       touch_down=args.touch_down, warm_start_flight=args.warm_start_flight,
                       warm_start_contacts=args.warm_start_contacts,
                       free_durations=args.free_durations)
    if args.refine < 0:
        raise ValueError(f"--refine must be at least 0, got {args.refine}")
    problem = load_problem(args.task, args.repr, h=args.h, **formulation)
    check_boundaries(problem)  # also: unknown task, bad file, joint limits
    if not args.no_reach_check and read_task(args.task).flip is not None:
        print("reach check: skipped, the phase durations are decisions" if problem.free_durations else check_reach(problem).line(),
              flush=True)
    if args.simulate:
        from .sim.model import check_terrain

        check_terrain(problem.terrain)
    warm_start = None
    if args.warm_start is not None:
        from .io import load_trajectory
        from .warmstart import check_warm_start

        warm_start = load_trajectory(args.warm_start)
        check_warm_start(problem, warm_start)
    check_output_dir(out)

    def progress(it):
        print(f"iter {it['iteration']:4d}  objective {it['objective']: .6e}  inf_pr {it['inf_pr']:.2e}  "
              f"inf_du {it['inf_du']:.2e}  {it['elapsed_s']:7.1f} s", flush=True)

    def solve(stop: str):
        return run_task(args.task, args.repr, sigma=args.sigma, seed=args.seed, on_iteration=None if args.quiet else progress,
                        warm_start=warm_start, h=args.h, refine=args.refine, stop=stop, **formulation, **options)

    result = solve(args.stop)
    record, report = summary(result), None
    if args.simulate and not result.interrupted:
        from .sim import simulation_summary

        report, record["simulation"] = simulation_summary(result)
        if not record["simulation"]["executed"] and result.options.get("stopped_verified"):
            print(f"the first verified iterate ({result.iterations} iterations) does not execute in MuJoCo: solving again, "
                  "to Ipopt's optimum (--stop converged), whose lower cost is a smoother plan", flush=True)
            first = {"iterations": result.iterations, "wall_time_s": result.wall_time_s, "simulation": record["simulation"]}
            result = solve("converged")
            record, report = summary(result), None
            record["first_verified"] = first
            if not result.interrupted:
                report, record["simulation"] = simulation_summary(result)
    save_result(result, out / "result.npz")
    with atomic_write(out / "summary.json", "w") as file:
        file.write(json.dumps(record, indent=2) + "\n")
    if not args.no_viz:
        from .viz import plot_result, write_html

        replace_into(out / "motion.html", lambda path: write_html(result, path, simulated=report))
        replace_into(out / "plots.png", lambda path: plot_result(result, path))
        if report is not None:
            from .viz.plots import plot_simulation

            replace_into(out / "sim.png", lambda path: plot_simulation(result, report, path))
    print(format_summary(record, flight=has_flight(result.in_contact)))
    if "simulation" in record:
        from .simulate_cli import format_report

        print("simulation (MuJoCo, lietraj simulate's defaults):\n"
              + (format_report(report) if report else f"simulate -> NOT executed: {record['simulation']['error']}"))
    if not result.converged:
        step = result.options["refinement"][-1]["h"] if args.refine else args.h
        final = load_problem(args.task, args.repr, h=step, **formulation)
        print("most violated constraint rows at the last iterate:\n" + _most_violated(final, result.decision))
    print(f"wrote {out}/")
    code, why = solve_exit(result, record.get("simulation"))
    if code:
        print(f"lietraj: {EXIT_CODES[code]}: {why}", file=sys.stderr)
    print(verdict_line(code, SOLVE_EXITS[code]))
    return code


def solve_exit(result, simulation: dict | None = None) -> tuple[int, str]:
    """(exit code, why) of a finished solve: the first of interrupted, not converged, task not done, not verified,
    and (with a ``simulation`` summary, :func:`lietraj.sim.simulation_summary`) not executed."""
    if result.interrupted:
        return 130, f"stopped by Ctrl-C after {result.iterations} iterations; the last iterate is written"
    if not result.converged:
        return 1, f"Ipopt status {result.status}: {result.message} (constraint violation {result.constraint_violation:.2e})"
    if not result.task_done:
        return 3, "the motion does not do the task (target, flip or handstand; see the summary)"
    report = result.verify or {}
    if not report.get("passed"):
        paper = result.dynamics == "node" and result.integration != "trapezoid"  # (the trapezoid needs the node form)
        hint = "; planned with the paper's node dynamics: try --dynamics average" if paper else ""
        return 4, "failed " + ", ".join(report.get("failed") or ["(no report)"]) + hint
    if simulation is not None and not simulation["executed"]:
        why = simulation.get("error") or ", ".join(simulation["failed"])
        reasons = [simulation["fall_reason"]] if simulation.get("fall_reason") else []
        reasons += simulation.get("limit_reasons") or []
        return 5, f"in MuJoCo: {why}" + (f" ({'; '.join(reasons)})" if reasons else "")
    return 0, ""


def _most_violated(problem, z) -> str:
    """The worst rows of a problem's constraints at z, by kind, node and point."""
    from .transcription import Transcription, format_violations

    return format_violations(Transcription(problem).most_violated(z))
