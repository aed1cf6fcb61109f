"""``lietraj study table | noise | report``: the study's sweeps and reports on the command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..problem import DYNAMICS_FORMS, FORCE_BOUND_FORMS
from ..representations import REPRESENTATIONS
from ..tasks import STUDY_TASKS
from .durations import DURATION_TASKS, FREE_FRACTION

DEFAULT_OUT = Path("runs/study")
NOISE_TASKS = ("walk", "big-jump", "backflip", "sideflip")
NOISE_REPRESENTATIONS = ("rpy", "quat1", "quat2", "se3")
NOISE_SIGMAS = (1e-6, 1e-3, 0.1, 0.5)
ABLATION_REPRESENTATIONS = ("se3", "quat2")


def add_study_parser(commands: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the study sub-command (with ``table``, ``noise``, ``report``) to an argparse subparsers object."""
    study = commands.add_parser("study", help="reproduce the study: Table III, Table IV and Fig. 3 (resumable, parallel)",
                                description="Reproduce the study. Results go to DIR/study.sqlite; a rerun skips finished runs.")
    sub = study.add_subparsers(dest="study_command", required=True)

    table = sub.add_parser("table", help="Table III: every task x representation, no noise (30 runs)")
    _sweep_arguments(table, STUDY_TASKS, tuple(REPRESENTATIONS))

    noise = sub.add_parser("noise", help="Table IV and Fig. 3: noisy warm starts (640 runs)")
    _sweep_arguments(noise, NOISE_TASKS, NOISE_REPRESENTATIONS)
    noise.add_argument("--sigmas", nargs="+", type=float, default=list(NOISE_SIGMAS), metavar="SIGMA",
                       help="standard deviations of the warm-start noise (default: %(default)s)")
    noise.add_argument("--seeds", type=int, default=10, metavar="N", help="replicates per sigma, seeds 0..N-1 (default: 10)")

    ablation = sub.add_parser("ablation", help="Table III's se3 and quat2 rows under each force-bound form and joint-limit set, "
                                               "and under the average dynamics (84 runs)",
                              description="Beyond the paper: each task x representation under every form of the force bound "
                                          "(norm, scaled, squared) with the reference models' joint limits and with example-robot-data's, "
                                          "with the paper's node dynamics; and with the average dynamics under the study's force bound and limits.")
    _sweep_arguments(ablation, STUDY_TASKS, ABLATION_REPRESENTATIONS, Path("runs/ablation"))
    ablation.add_argument("--forms", nargs="+", default=list(FORCE_BOUND_FORMS), choices=list(FORCE_BOUND_FORMS), metavar="FORM",
                          help="force-bound forms (default: %(default)s)")
    ablation.add_argument("--dynamics", nargs="+", default=list(DYNAMICS_FORMS), choices=list(DYNAMICS_FORMS), metavar="FORM",
                          help="forms of the node dynamics (default: %(default)s; other than node: with the study's force bound and limits only)")

    durations = sub.add_parser("durations", help="the paper's claim on variable steps: each task with fixed and with free phase durations",
                               description="Each task x representation with the task file's phase durations fixed and with every "
                                           "duration a decision within +-F of the file's (the file's formulation otherwise); "
                                           "writes DIR/durations.md with iterations, success and the verifier's verdict.")
    _sweep_arguments(durations, DURATION_TASKS, ABLATION_REPRESENTATIONS, Path("runs/durations"))
    durations.add_argument("--free", type=float, nargs="+", default=[FREE_FRACTION], metavar="F",
                           help="fractions each phase's duration may move (default: %(default)s)")

    again = sub.add_parser("reverify", help="check every stored run again with the current verifier, from its kept result file")
    again.add_argument("dir", type=Path, help="the study folder (holding study.sqlite and results/)")

    report = sub.add_parser("report", help="render table3.md/csv, table4.md and fig3.png from DIR/study.sqlite, no solving")
    report.add_argument("dir", type=Path, help="the study folder (holding study.sqlite)")
    return study


def _sweep_arguments(parser: argparse.ArgumentParser, tasks: tuple[str, ...], reps: tuple[str, ...], out: Path = DEFAULT_OUT) -> None:
    parser.add_argument("--out", type=Path, default=out, metavar="DIR", help="study folder (default: %(default)s); "
                        "results go to DIR/study.sqlite, each run's result file to DIR/results/")
    parser.add_argument("--tasks", nargs="+", default=list(tasks), metavar="TASK", help="tasks (default: %(default)s)")
    parser.add_argument("--reps", nargs="+", default=list(reps), choices=list(REPRESENTATIONS), metavar="REPR",
                        help="representations (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="worker processes (default: one per core)")
    parser.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                        help="run on this Dask distributed cluster instead (needs: pip install lietraj[dask])")
    parser.add_argument("--timeout", type=float, default=1800.0, metavar="S", help="time limit per run in seconds (default: 1800)")
    parser.add_argument("--max-iter", type=int, default=None, metavar="N", help="Ipopt iteration limit (study: 200)")
    parser.add_argument("--simulate", action="store_true",
                        help="also run each plan in MuJoCo (lietraj simulate's defaults) and store its figures with the run "
                             "(runs of their own: a store's runs without them are solved again)")
    parser.add_argument("--retry-failed", action="store_true", help="run again the runs stored as error or timeout")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run_study_command(args: argparse.Namespace) -> int:
    """Run a parsed ``study`` command; returns the exit code (2 on bad input, 130 if interrupted)."""
    try:
        if args.study_command == "report":
            return _report(args)
        if args.study_command == "reverify":
            return _reverify(args)
        return _sweep(args)
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        print(f"lietraj study: error: {error}", file=sys.stderr)
        return 2


def _sweep(args: argparse.Namespace) -> int:
    import functools

    from ..tasks import task_path
    from .report import DATABASE, render
    from .ablation import ablation_variants
    from .sweep import grid, solve_summary, sweep

    for task in args.tasks:
        task_path(task)  # unknown tasks fail here, not in 640 workers
    if args.workers is not None and args.workers < 1:
        raise ValueError("--workers must be at least 1")
    if args.timeout <= 0:
        raise ValueError("--timeout must be positive")
    options = {} if args.max_iter is None else {"max_iter": args.max_iter}
    variants = [options]
    if args.study_command == "table":
        specs, which = grid(args.tasks, args.reps), ("table3",)
    elif args.study_command == "ablation":
        specs, which = grid(args.tasks, args.reps), ("ablation",)
        variants = [{**options, "force_bound": form, "stock_limits": stock, "dynamics": dynamics}
                    for form, stock, dynamics in ablation_variants(args.forms, args.dynamics)]
    elif args.study_command == "durations":
        if any(not 0 < f < 1 for f in args.free):
            raise ValueError("--free takes fractions between 0 and 1")
        specs, which = grid(args.tasks, args.reps), ("durations",)
        variants = [options] + [{**options, "free_durations": f} for f in args.free]
    else:
        if args.seeds < 1 or any(s <= 0 for s in args.sigmas):
            raise ValueError("--seeds must be at least 1 and every sigma positive")
        specs, which = grid(args.tasks, args.reps, args.sigmas, args.seeds), ("noise",)
    if args.simulate:
        variants = [{**variant, "simulate": True} for variant in variants]
    runner = functools.partial(solve_summary, keep=args.out / "results")
    for variant in variants:
        stats = sweep(specs, args.out / DATABASE, options=variant, timeout_s=args.timeout, workers=args.workers, runner=runner,
                      scheduler=args.scheduler, retry_failed=args.retry_failed, progress=None if args.quiet else sys.stderr)
        print(f"{stats.total} runs{_variant_name(variant)}: {stats.skipped} stored earlier, {stats.finished} run now ({stats.failed} failed)"
              + ("; interrupted, rerun the same command to resume" if stats.interrupted else ""))
        if stats.interrupted:
            return 130
    for path in render(args.out, which=which):
        print(f"wrote {path}")
    return 0


def _variant_name(options: dict) -> str:
    if "free_durations" in options:
        return f" (durations free within +-{options['free_durations']:.0%})"
    if "force_bound" not in options:
        return ""
    return (f" (force bound {options['force_bound']}, {'stock' if options['stock_limits'] else 'reference'} limits, "
            f"{options['dynamics']} dynamics)")


def _reverify(args: argparse.Namespace) -> int:
    from .report import render
    from .reverify import reverify

    checked, missing = reverify(args.dir)
    print(f"verified {checked} runs again" + (f"; {missing} kept no result file" if missing else ""))
    for path in render(args.dir):
        print(f"wrote {path}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import render

    written = render(args.dir)
    if not written:
        print(f"lietraj study: no runs in {args.dir}", file=sys.stderr)
        return 1
    for path in written:
        print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m lietraj.study.cli study ...``) until the main CLI wires it in."""
    parser = argparse.ArgumentParser(prog="lietraj")
    add_study_parser(parser.add_subparsers(dest="command", required=True))
    return run_study_command(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
