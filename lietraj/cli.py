"""The lietraj command: solve tasks, list them, look at results, verify trajectories, run the study, profile.

Each command's --help lists its options; 'lietraj solve --help' and 'lietraj verify --help' also list
their exit codes. --json prints JSON on standard output instead of text, in every command that has it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ._version import __version__
from .problem import DYNAMICS_FORMS, FORCE_BOUND_FORMS
from .representations import REPRESENTATIONS

#: What each exit code of ``lietraj solve`` / ``lietraj verify`` means.
EXIT_CODES = {0: "done", 1: "not converged", 2: "bad input", 3: "task not done", 4: "verification failed", 130: "interrupted"}

#: The exit codes of ``lietraj solve`` explained, for its --help (the outputs are written in every case but 2).
SOLVE_EXITS = {0: "converged, task done and verified", 1: "the solve did not converge", 2: "nothing solved, nothing written",
               3: "converged, but the motion does not do the task", 4: "converged and task done, but the verifier failed it",
               130: "stopped by Ctrl-C; the last iterate is written"}

#: The exit codes of ``lietraj verify`` explained, for its --help.
VERIFY_EXITS = {0: "every check within its tolerance", 2: "nothing verified (unreadable file, unknown robot)",
                4: "a check beyond its tolerance", 130: "stopped by Ctrl-C"}

#: export's --csv / --json without a FILE: standard output.
STDOUT = Path("-")

#: The unit of each figure of the verify table (a check of lietraj.verify.TOLERANCES, the drift, the feedback torque).
UNITS = {
    "base_wrench": "N, N m", "torque_excess": "N m", "torque_mismatch": "N m", "friction_excess": "N", "force_bound_excess": "N",
    "contact_height": "m", "slip": "m", "force_off_contact": "N", "position_mismatch": "m", "penetration": "m", "body_below_ground": "m", "joint_position_excess": "rad",
    "joint_velocity_excess": "rad/s", "velocity_integration": "m/s, rad/s", "joint_integration": "rad", "start_position": "m",
    "start_rotation": "rad", "target_position": "m", "target_rotation": "rad", "end_velocity": "m/s, rad/s",
    "linear_momentum": "m/s", "angular_momentum": "rad/s", "com_acceleration": "m/s^2", "ballistic_flight": "m",
    "rollout_base_position": "m", "rollout_base_rotation": "rad", "rollout_com": "m", "rollout_contact_points": "m",
    "drift_position_m": "m", "drift_rotation_rad": "rad", "rollout_feedback_torque": "N m"}

#: The checks of a flight phase (a node with no point in contact): "n/a" in the verify table of a motion without one.
FLIGHT_CHECKS = ("ballistic_flight", "rollout_base_position", "rollout_base_rotation", "rollout_com", "rollout_contact_points",
                 "rollout_feedback_torque")


def exit_codes_help(meanings: dict[int, str]) -> str:
    """The "exit codes:" block of a command's --help (argparse.RawDescriptionHelpFormatter keeps its lines)."""
    return "exit codes (the last line of the text output says which):\n" + "\n".join(
        f"  {code:<4} {EXIT_CODES[code]}: {why}" for code, why in meanings.items())


def verdict_line(code: int, why: str) -> str:
    """The last line of ``lietraj solve`` and ``lietraj verify``: the verdict, why, and the exit code."""
    return f"verdict: {EXIT_CODES[code]} ({why}), exit {code}"


def build_parser() -> argparse.ArgumentParser:
    """The parser of the lietraj command and its sub-commands."""
    parser = argparse.ArgumentParser(prog="lietraj", description=__doc__)
    parser.add_argument("--version", action="version", version=f"lietraj {__version__}", help="print lietraj's version and exit")
    commands = parser.add_subparsers(dest="command", required=True)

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
    solve.add_argument("--force-bound", default=None, choices=list(FORCE_BOUND_FORMS),
                       help="form of the force-bound rows (default: the task file's, else norm, the paper's)")
    solve.add_argument("--dynamics", default=None, choices=list(DYNAMICS_FORMS),
                       help="node dynamics: node (velocity terms at v_k, the paper's) or average (of v_k and v_k+1; "
                            "physically consistent across impacts and fast turns) (default: the task file's, else average)")
    solve.add_argument("--stock-limits", action="store_true", help="ignore the task file's [joint_limits]: the URDF's limits as they are")
    solve.add_argument("--ipopt", action="append", default=[], metavar="KEY=VALUE", help="an Ipopt option (repeatable), checked before the solve")

    check = commands.add_parser("verify", help="verify a trajectory: a result .npz, or the CSV / JSON layout of docs/verification.md",
                                epilog=exit_codes_help(VERIFY_EXITS), formatter_class=argparse.RawDescriptionHelpFormatter,
                                description="Check a trajectory's physics with Pinocchio alone (docs/verification.md) "
                                            "and print each check's worst value against its tolerance.")
    check.add_argument("trajectory", type=Path, help="a result .npz, or a trajectory .csv / .json (lietraj export)")
    check.add_argument("--robot", default=None, help="a study robot by name (default: the file's robot)")
    check.add_argument("--urdf", type=Path, default=None, help="a URDF (free-flyer root added unless it declares its own floating joint) instead of a study robot")
    check.add_argument("--contact-frames", default=None, metavar="FRAMES",
                       help="with --urdf: comma-separated URDF frames that are the contact points (default: the file's)")
    check.add_argument("--mu", type=float, default=None, help="friction coefficient (default: the file's, else 0.9)")
    check.add_argument("--force-limit", type=float, default=None, help="bound on each contact force's norm, N (default: the file's, else 1.5 m g)")
    check.add_argument("--json", action="store_true", help="print the report as JSON on standard output instead of the table")

    commands.add_parser("tasks", help="list the tasks: the study's six, then the other examples")

    show = commands.add_parser("show", help="open a result in the 3D viewer, or write a self-contained HTML player")
    show.add_argument("result", type=Path, help="a result .npz (lietraj solve's result.npz)")
    show.add_argument("--html", type=Path, default=None, metavar="FILE", help="write the player to FILE instead of opening the viewer")

    plot = commands.add_parser("plot", help="plot base motion, torques and contact forces of a result")
    plot.add_argument("result", type=Path, help="a result .npz (lietraj solve's result.npz)")
    plot.add_argument("--png", type=Path, default=None, metavar="FILE", help="the image to write (default: plots.png beside the result)")

    export = commands.add_parser("export", help="export a result's trajectory as CSV or JSON (the layout lietraj verify reads)")
    export.add_argument("result", type=Path, help="a result .npz (lietraj solve's result.npz)")
    export.add_argument("--csv", nargs="?", type=Path, const=STDOUT, default=None, metavar="FILE",
                        help="write the trajectory as CSV to FILE; without FILE, print it on standard output")
    export.add_argument("--json", nargs="?", type=Path, const=STDOUT, default=None, metavar="FILE",
                        help="write the trajectory as JSON to FILE; without FILE, print it on standard output")

    profile = commands.add_parser("profile", help="time each callback against the Pinocchio floor")
    profile.add_argument("task", help="a task's name (see: lietraj tasks) or a .toml task file")
    profile.add_argument("--repr", nargs="+", default=list(REPRESENTATIONS), choices=list(REPRESENTATIONS),
                         help="the representations to time (default: all)")
    profile.add_argument("--repeats", type=int, default=20, help="calls per callback (median and IQR)")
    profile.add_argument("--json", action="store_true", help="print the records as a JSON list on standard output instead of the table")

    from .study import add_study_parser

    add_study_parser(commands)
    from .sim.cli import add_simulate_parser

    add_simulate_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .sim.cli import run_simulate_command
    from .study import run_study_command

    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {"solve": _solve, "tasks": _tasks, "show": _show, "plot": _plot, "export": _export, "profile": _profile,
                "verify": _verify, "simulate": run_simulate_command, "study": run_study_command}
    try:
        return handlers[args.command](args)
    except (ValueError, FileNotFoundError) as error:
        print(f"lietraj: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # during set-up or while writing: files are written whole or not at all
        print("lietraj: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`, which has closed it
        sys.stderr.close()
        return 0


def _solve(args) -> int:
    from .io import atomic_write, save_result
    from .nlp import FAST_OPTIONS
    from .preflight import check_boundaries, check_ipopt_options, check_output_dir, parse_ipopt_option, replace_into
    from .run import run_task, summary
    from .tasks import load_problem

    out = args.out or Path("runs") / f"{Path(args.task).stem}-{args.repr}"
    options = dict(FAST_OPTIONS) if args.fast else {}
    if args.max_iter is not None:
        if args.max_iter < 1:
            raise ValueError(f"--max-iter must be at least 1, got {args.max_iter}")
        options["max_iter"] = args.max_iter
    options.update(parse_ipopt_option(text) for text in args.ipopt)
    check_ipopt_options(options)
    formulation = dict(stock_limits=args.stock_limits, force_bound=args.force_bound, dynamics=args.dynamics)
    if args.refine < 0:
        raise ValueError(f"--refine must be at least 0, got {args.refine}")
    problem = load_problem(args.task, args.repr, h=args.h, **formulation)
    check_boundaries(problem)  # also: unknown task, bad file, joint limits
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

    result = run_task(args.task, args.repr, sigma=args.sigma, seed=args.seed, on_iteration=None if args.quiet else progress,
                      warm_start=warm_start, h=args.h, refine=args.refine, **formulation, **options)
    save_result(result, out / "result.npz")
    record = summary(result)
    with atomic_write(out / "summary.json", "w") as file:
        file.write(json.dumps(record, indent=2) + "\n")
    if not args.no_viz:
        from .viz import plot_result, write_html

        replace_into(out / "motion.html", lambda path: write_html(result, path))
        replace_into(out / "plots.png", lambda path: plot_result(result, path))
    print(format_summary(record, flight=has_flight(result.in_contact)))
    if not result.converged:
        step = result.options["refinement"][-1]["h"] if args.refine else args.h
        final = load_problem(args.task, args.repr, h=step, **formulation)
        print("most violated constraint rows at the last iterate:\n" + _most_violated(final, result.decision))
    print(f"wrote {out}/")
    code, why = solve_exit(result)
    if code:
        print(f"lietraj: {EXIT_CODES[code]}: {why}", file=sys.stderr)
    print(verdict_line(code, SOLVE_EXITS[code]))
    return code


def solve_exit(result) -> tuple[int, str]:
    """(exit code, why) of a finished solve: the first of interrupted, not converged, task not done, not verified."""
    if result.interrupted:
        return 130, f"stopped by Ctrl-C after {result.iterations} iterations; the last iterate is written"
    if not result.converged:
        return 1, f"Ipopt status {result.status}: {result.message} (constraint violation {result.constraint_violation:.2e})"
    if not result.task_done:
        return 3, "the motion does not do the task (target, flip or handstand; see the summary)"
    report = result.verify or {}
    if not report.get("passed"):
        hint = "; planned with the paper's node dynamics: try --dynamics average" if result.dynamics == "node" else ""
        return 4, "failed " + ", ".join(report.get("failed") or ["(no report)"]) + hint
    return 0, ""


def has_flight(in_contact) -> bool:
    """Whether a contact schedule (N+1, P) has a node with no point in contact (a flight phase)."""
    contact = np.asarray(in_contact, dtype=bool)
    return bool(contact.size) and not contact.any(axis=1).all()


def format_verify(report: dict, flight: bool = True) -> str:
    """The verifier's report, one line per check: value and unit, tolerance, verdict; the drift after.

    A check that cannot be made (NaN, e.g. no target stored) says "not checked"; without a ``flight``
    phase the flight checks (:data:`FLIGHT_CHECKS`) do not apply and say "n/a"."""
    from .verify import DRIFT_THRESHOLD, TOLERANCES

    def line(key: str, bound: str, verdict: str) -> str:
        applies = flight or key not in FLIGHT_CHECKS
        value = f"{report.get(key, float('nan')):10.3e}" if applies else f"{'-':>10}"
        return f"  {key:<24} {value} {UNITS.get(key, ''):<10} {bound}  {verdict if applies else 'n/a (no flight phase)'}"

    def check(key: str, limit: float) -> str:
        value = report.get(key, float("nan"))
        return "not checked" if value != value else ("ok" if value <= limit else "FAILED")

    lines = [line(key, f"tolerance {limit:.0e}", check(key, limit)) for key, limit in TOLERANCES.items()]
    lines += [line(key, f"threshold {limit:.0e}", "(a figure, not a failure)") for key, limit in DRIFT_THRESHOLD.items()]
    if "rollout_feedback_torque" in report:
        lines.append(line("rollout_feedback_torque", "added by the flight replay's joint tracking", "(a figure)"))
    verdict = "passed" if report.get("passed") else "FAILED: " + ", ".join(report.get("failed", []))
    return "\n".join(lines + [f"verify -> {verdict}"])


def _most_violated(problem, z) -> str:
    """The worst rows of a problem's constraints at z, by kind, node and point."""
    from .transcription import Transcription, format_violations

    return format_violations(Transcription(problem).most_violated(z))


def format_summary(record: dict, flight: bool = True) -> str:
    """A human-readable block of a run's summary (``flight``: whether the motion has a flight phase)."""
    lines = [
        f"task {record['task']} ({record['robot']}), representation {record['representation']}",
        f"formulation: {record['dynamics']} dynamics, force bound {record['force_bound']}, "
        + ("the URDF's joint limits" if record["stock_limits"] else "joint limits with the task file's overrides")
        + (f"; warm start from {record['warm_start']}" if record.get("warm_start") else ""),
        *([] if not record.get("refinement") else ["grid refinement: " + " -> ".join(
            f"h {level['h']:g} s ({level['iterations']} iterations{'' if level['converged'] else ', not converged'})"
            for level in record["refinement"])]),
        f"status {record['status']}: {record['message']}" + ("  [interrupted]" if record["interrupted"] else ""),
        f"converged {record['converged']}, task done {record['task_done']}"
        + ("" if record["flip_angle_rad"] is None else f", flip angle {record['flip_angle_rad']:.3f} rad")
        + ("" if record.get("inverted_fraction") is None else f", base upside down at {record['inverted_fraction']:.0%} of its inverted phase"),
        f"iterations {record['iterations']}, evaluations: objective {record['obj_evals']}, gradient {record['grad_evals']}, "
        f"constraints {record['con_evals']}, Jacobian {record['jac_evals']}",
        f"cost {record['cost']:.6g}, constraint violation {record['constraint_violation']:.2e}",
        f"wall time {record['wall_time_s']:.2f} s ({record['callback_time_s']:.2f} s in lietraj's callbacks)",
        f"size: {record['n_nodes']} nodes, {record['n_variables']} variables, {record['n_constraints']} constraints, "
        f"{record['jac_nnz']} Jacobian non-zeros",
        "verify:",
        format_verify(record["verify"], flight),
    ]
    if record.get("diagnostics"):
        worst = record.get("diagnostics_worst", {})
        lines.append(f"chart ({record['representation']}): " + ", ".join(
            f"{name} {value:.3g}" + (f" (worst {worst[name][0]:.3g} at iteration {worst[name][1]})" if name in worst else "")
            for name, value in record["diagnostics"].items()))
    return "\n".join(lines)


def _tasks(args) -> int:
    from .tasks import STUDY_TASKS, available_tasks, read_task

    names = available_tasks()
    width = max(len("task"), *map(len, names))
    sections = (("The study's six tasks (the paper's):", [n for n in STUDY_TASKS if n in names]),
                ("Other examples:", [n for n in names if n not in STUDY_TASKS]))
    for i, (title, section) in enumerate(sections):
        print(("\n" if i else "") + title)
        print(f"{'task':<{width}} {'robot':<7} {'duration':>9} {'nodes':>6}  {'dynamics':<8}  description")
        for name in section:
            spec = read_task(name)
            print(f"{name:<{width}} {spec.robot_name:<7} {spec.duration_s:8.2f}s {spec.n_nodes:6d}  {spec.dynamics:<8}  "
                  f"{spec.description}")
    return 0


def _show(args) -> int:
    from .io import load_result
    from .viz import show_live, write_html

    result = load_result(args.result)
    if args.html:
        write_html(result, args.html)
        print(f"wrote {args.html}")
    else:
        show_live(result)
    return 0


def _plot(args) -> int:
    from .io import load_result
    from .viz import plot_result

    png = args.png or args.result.with_name("plots.png")
    plot_result(load_result(args.result), png)
    print(f"wrote {png}")
    return 0


def _export(args) -> int:
    import tempfile

    from .io import export_csv, export_json, load_result

    if args.csv is None and args.json is None:
        raise ValueError("export needs --csv [FILE] or --json [FILE]")
    if args.csv == args.json == STDOUT:
        raise ValueError("only one of --csv and --json can print on standard output; give the other a FILE")
    result = load_result(args.result)
    for path, write in ((args.csv, export_csv), (args.json, export_json)):
        if path == STDOUT:
            with tempfile.TemporaryDirectory() as folder:
                print(write(result, Path(folder) / "trajectory").read_text(), end="")
        elif path is not None:
            write(result, path)
            print(f"wrote {path}", file=sys.stderr if STDOUT in (args.csv, args.json) else sys.stdout)
    return 0


def _verify(args) -> int:
    import dataclasses

    from .io import load_trajectory
    from .robots import load_robot, robot_from_urdf, robot_of
    from .verify import verify

    trajectory = load_trajectory(args.trajectory)
    frames = args.contact_frames.split(",") if args.contact_frames else trajectory.contact_frames or list(trajectory.contact_names)
    if args.urdf is not None:
        robot = robot_from_urdf(args.urdf, frames)
    elif args.robot is not None:
        robot = load_robot(args.robot)
    else:
        robot = robot_of(trajectory)
    missing = [c for c in trajectory.contact_names if c not in robot.contact_points and not robot.model.existFrame(c)]
    if missing:
        raise ValueError(f"robot {robot.name!r} has no contact frames {missing}")
    overrides = {k: v for k, v in (("friction_coefficient", args.mu), ("force_limit", args.force_limit)) if v is not None}
    report = verify(dataclasses.replace(trajectory, **overrides), robot)
    code, flight = (0 if report["passed"] else 4), has_flight(trajectory.in_contact)
    print(json.dumps(report, indent=1) if args.json else f"{args.trajectory}: robot {robot.name}\n{format_verify(report, flight)}")
    if code:
        print(f"lietraj: verification failed: {', '.join(report['failed'])}", file=sys.stderr)
    if not args.json:
        print(verdict_line(code, VERIFY_EXITS[0] if code == 0 else "failed " + ", ".join(report["failed"])))
    return code



def _profile(args) -> int:
    from .profile import format_records, profile_problem
    from .tasks import load_problem

    records = [r for rep in args.repr for r in profile_problem(load_problem(args.task, rep), repeats=args.repeats)]
    print(json.dumps(records, indent=1) if args.json else format_records(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
