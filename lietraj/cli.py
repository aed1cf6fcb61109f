"""The lietraj command: solve tasks, list them, start one for your own robot, look at results, verify
trajectories, run the study, profile.

Each command's --help lists its options; 'lietraj solve --help' and 'lietraj verify --help' also list
their exit codes. --json prints JSON on standard output instead of text, in every command that has it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._version import __version__
from .representations import REPRESENTATIONS
from .solve_cli import add_solve_parser, run_solve
from .verdicts import (EXIT_CODES, FLIGHT_CHECKS, SOLVE_EXITS, UNITS, VERIFY_EXITS, exit_codes_help, format_verify,
                       has_flight, verdict_line)

__all__ = ["EXIT_CODES", "FLIGHT_CHECKS", "SOLVE_EXITS", "UNITS", "VERIFY_EXITS", "build_parser", "main", "verdict_line"]

#: export's --csv / --json without a FILE: standard output.
STDOUT = Path("-")


def build_parser() -> argparse.ArgumentParser:
    """The parser of the lietraj command and its sub-commands."""
    parser = argparse.ArgumentParser(prog="lietraj", description=__doc__)
    parser.add_argument("--version", action="version", version=f"lietraj {__version__}", help="print lietraj's version and exit")
    commands = parser.add_subparsers(dest="command", required=True)

    add_solve_parser(commands)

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

    task_check = commands.add_parser("check", help="read a task file and build its problem without solving it: the NLP's size and the warnings",
                                     description="Check a task as lietraj solve does before its first iteration, build its NLP (no Ipopt), "
                                                 "and print its size and every warning (an angle that looks like degrees). "
                                                 "Exit 0 when it builds (warnings allowed), 2 on an error.")
    task_check.add_argument("task", help="a task's name (see: lietraj tasks) or a .toml task file")
    task_check.add_argument("--repr", default="se3", choices=list(REPRESENTATIONS), help="floating-base representation")
    task_check.add_argument("--json", action="store_true", help="print the size and the warnings as JSON on standard output")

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
    from .simulate_cli import add_simulate_parser

    add_simulate_parser(commands)
    from .init_cli import add_init_parsers

    add_init_parsers(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    from .init_cli import run_init, run_robots
    from .simulate_cli import run_simulate_command
    from .study import run_study_command

    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {"solve": run_solve, "tasks": _tasks, "show": _show, "plot": _plot, "export": _export, "profile": _profile,
                "verify": _verify, "check": _check, "simulate": run_simulate_command, "study": run_study_command,
                "robots": run_robots, "init": run_init}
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


def _tasks(args) -> int:
    from .tasks import STUDY_TASKS, available_tasks, read_task

    names = available_tasks()
    width = max(len("task"), *map(len, names))
    sections = (("The study's six tasks (the paper's; their settings: docs/study-settings.md):",
                 [n for n in STUDY_TASKS if n in names]),
                ("Other examples:", [n for n in names if n not in STUDY_TASKS]))
    for i, (title, section) in enumerate(sections):
        print(("\n" if i else "") + title)
        print(f"{'task':<{width}} {'robot':<7} {'duration':>9} {'nodes':>6}  {'dynamics':<8}  description")
        for name in section:
            spec = read_task(name)
            print(f"{name:<{width}} {spec.robot_name:<7} {spec.duration_s:8.2f}s {spec.n_nodes:6d}  {spec.formulation.dynamics:<8}  "
                  f"{spec.description}")
    return 0


def _check(args) -> int:
    from .task_check import check_task, format_check

    record = check_task(args.task, args.repr)
    if args.json:
        print(json.dumps(record, indent=1))
        return 0
    count = len(record["warnings"])
    print(format_check(record))
    print(verdict_line(0, "the task builds its problem" + (f"; {count} warning{'s' * (count > 1)}" if count else "")))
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
                print(write(result, Path(folder) / "trajectory", relative_to=Path.cwd()).read_text(), end="")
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
