"""The ``lietraj`` command: solve tasks, list them, look at results, run the study, profile."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .representations import REPRESENTATIONS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lietraj", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    solve = commands.add_parser("solve", help="solve a task and write its outputs")
    solve.add_argument("task", help="a study task (see `lietraj tasks`) or a .toml task file")
    solve.add_argument("--repr", default="se3", choices=list(REPRESENTATIONS), help="floating-base representation")
    solve.add_argument("--sigma", type=float, default=0.0, help="std. dev. of Gaussian noise added to the warm start")
    solve.add_argument("--seed", type=int, default=0, help="seed of the warm-start noise")
    solve.add_argument("--max-iter", type=int, default=None, help="Ipopt iteration limit (study: 200)")
    solve.add_argument("--out", type=Path, default=None, help="output folder (default runs/TASK-REPR)")
    solve.add_argument("--no-viz", action="store_true", help="skip motion.html and plots.png")
    solve.add_argument("--fast", action="store_true", help="Ipopt's fast profile (lietraj.nlp.FAST_OPTIONS) instead of the study's")
    solve.add_argument("--quiet", action="store_true", help="no per-iteration lines")

    commands.add_parser("tasks", help="list the study tasks")

    show = commands.add_parser("show", help="open a result in the 3D viewer, or write a self-contained HTML player")
    show.add_argument("result", type=Path)
    show.add_argument("--html", type=Path, default=None)

    plot = commands.add_parser("plot", help="plot base motion, torques and contact forces of a result")
    plot.add_argument("result", type=Path)
    plot.add_argument("--png", type=Path, default=None)

    export = commands.add_parser("export", help="export a result's trajectory as CSV")
    export.add_argument("result", type=Path)
    export.add_argument("--csv", type=Path, required=True)

    profile = commands.add_parser("profile", help="time each callback against the Pinocchio floor")
    profile.add_argument("task", help="a study task or a .toml task file")
    profile.add_argument("--repr", nargs="+", default=list(REPRESENTATIONS), choices=list(REPRESENTATIONS))
    profile.add_argument("--repeats", type=int, default=20, help="calls per callback (median and IQR)")
    profile.add_argument("--json", action="store_true", help="print the records as a JSON list")

    from .study import add_study_parser, run_study_command

    add_study_parser(commands)

    args = parser.parse_args(argv)
    handlers = {"solve": _solve, "tasks": _tasks, "show": _show, "plot": _plot, "export": _export, "profile": _profile,
                "study": run_study_command}
    try:
        return handlers[args.command](args)
    except (ValueError, FileNotFoundError) as error:
        print(f"lietraj: error: {error}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`, which has closed it
        sys.stderr.close()
        return 0


def _solve(args) -> int:
    from .io import save_result
    from .run import run_task, summary

    out = args.out or Path("runs") / f"{Path(args.task).stem}-{args.repr}"
    from .nlp import FAST_OPTIONS

    options = dict(FAST_OPTIONS) if args.fast else {}
    if args.max_iter is not None:
        options["max_iter"] = args.max_iter

    def progress(it):
        print(f"iter {it['iteration']:4d}  objective {it['objective']: .6e}  inf_pr {it['inf_pr']:.2e}  "
              f"inf_du {it['inf_du']:.2e}  {it['elapsed_s']:7.1f} s", flush=True)

    result = run_task(args.task, args.repr, sigma=args.sigma, seed=args.seed,
                      on_iteration=None if args.quiet else progress, **options)
    out.mkdir(parents=True, exist_ok=True)
    save_result(result, out / "result.npz")
    record = summary(result)
    (out / "summary.json").write_text(json.dumps(record, indent=2) + "\n")
    if not args.no_viz:
        from .viz import plot_result, write_html

        write_html(result, out / "motion.html")
        plot_result(result, out / "plots.png")
    print(format_summary(record))
    if not result.converged:
        print("most violated constraint rows at the last iterate:\n" + _most_violated(args.task, args.repr, result.decision))
    print(f"wrote {out}/")
    return 0 if result.converged else 1


def _most_violated(task, representation: str, z) -> str:
    """The worst rows of a task's constraints at z, by kind, node and point."""
    from .tasks import load_problem
    from .transcription import Transcription, format_violations

    return format_violations(Transcription(load_problem(task, representation)).most_violated(z))


def format_summary(record: dict) -> str:
    """A human-readable block of a run's summary."""
    lines = [
        f"task {record['task']} ({record['robot']}), representation {record['representation']}",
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
        "verify: " + ", ".join(f"{k} {v:.2e}" for k, v in record["verify"].items() if k != "passed")
        + f"  -> {'passed' if record['verify'].get('passed') else 'FAILED'}",
    ]
    return "\n".join(lines)


def _tasks(args) -> int:
    from .tasks import available_tasks, read_task

    names = available_tasks()
    width = max(len("task"), *map(len, names))
    print(f"{'task':<{width}} {'robot':<7} {'duration':>9} {'nodes':>6}  description")
    for name in names:
        spec = read_task(name)
        print(f"{name:<{width}} {spec.robot:<7} {spec.duration_s:8.2f}s {spec.n_nodes:6d}  {spec.description}")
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
    from .io import export_csv, load_result

    export_csv(load_result(args.result), args.csv)
    print(f"wrote {args.csv}")
    return 0


def _profile(args) -> int:
    from .profile import format_records, profile_problem
    from .tasks import load_problem

    records = [r for rep in args.repr for r in profile_problem(load_problem(args.task, rep), repeats=args.repeats)]
    print(json.dumps(records, indent=1) if args.json else format_records(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
