"""The ``lietraj simulate`` subcommand, and the simulation report's table that ``lietraj solve --simulate`` prints
too (MuJoCo is loaded only when a simulation runs)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from .sim import CONTROLLERS, DEFAULT_CONTROLLER
from .verdicts import SIMULATE_EXITS, exit_codes_help

if TYPE_CHECKING:
    from .sim.run import SimulationReport


def add_simulate_parser(commands) -> None:
    """The ``simulate`` subcommand's arguments (docs/simulation.md)."""
    simulate = commands.add_parser(
        "simulate", help="run a plan in MuJoCo under a controller: executed or not (docs/simulation.md)",
        description="Run a plan in MuJoCo from its first state, the robot built from its Pinocchio model, under a "
                    "controller that commands only the joint torques, and judge it: executed when the robot did not "
                    "fall, ended near the plan's last pose, made and broke each planned contact on time, and kept its "
                    "joints within 1.2 times their velocity limits (every figure and its limit: docs/simulation.md).",
        epilog=exit_codes_help(SIMULATE_EXITS), formatter_class=argparse.RawDescriptionHelpFormatter)
    simulate.add_argument("trajectory", type=Path, help="a result .npz, or the CSV / JSON layout of docs/verification.md")
    simulate.add_argument("--controller", choices=CONTROLLERS, default=None,
                          help=f"track: plan torques and joint PD; balance: whole-body task-space inverse dynamics; lqr: plan torques and "
                               "time-varying LQR feedback along the plan; lqr-balance: the LQR until the first touch-down, then balance; "
                               f"auto: the task file's own controller, else lqr-balance on a plan that leaves the ground at rest, else balance (default {DEFAULT_CONTROLLER})")
    simulate.add_argument("--frequency", type=float, default=None, metavar="HZ",
                          help="bandwidth of the PD loops (default: track 10 Hz on the joints; balance 5 Hz on the base and joints, "
                               "slower for a robot whose centre of mass stands higher than 0.3 m: 3.5 Hz for the G1, 2.9 Hz for the Talos)")
    simulate.add_argument("--damping", type=float, default=None, metavar="RATIO", help="damping ratio of the PD loops (default 1)")
    simulate.add_argument("--dt", type=float, default=1e-3, metavar="S", help="the control period (default 1 ms; MuJoCo steps at a quarter of it)")
    simulate.add_argument("--trials", type=int, default=None, metavar="N",
                          help="instead, N perturbed trials: every link's mass within +-5 %%, friction 0.7, a 0.2 m/s push in "
                               "a random direction at the middle of a random stance, 2 ms of sensing delay; a line each and the "
                               "share executed (exit 0 when at least 90 %% execute)")
    simulate.add_argument("--seed", type=int, default=0, help="the first trial's seed (--trials; default 0)")
    simulate.add_argument("--json", action="store_true", help="print the report's figures as JSON")
    simulate.add_argument("--png", type=Path, default=None, metavar="FILE", help="also plot the simulated base beside the plan's into FILE")
    simulate.add_argument("--html", type=Path, default=None, metavar="FILE",
                          help="also write the 3D player into FILE, the simulated robot a ghost beside the plan's")


def format_report(report: SimulationReport) -> str:
    """The report's figures, one a line with their limits, the fall and what went beyond the limits if any, and the
    verdict last."""
    from .sim.run import EXECUTED

    lines = [f"  {key:<30} {value:12.4g}  {f'(limit {EXECUTED[key]:g})' if key in EXECUTED else ''}"
             for key, value in report.figures.items()]
    lines += [f"  fell: {report.fall_reason}"] if report.fell else []
    lines += [f"  beyond the limits: {why}" for why in report.limit_reasons]
    return "\n".join(lines + ["simulate -> executed" if report.executed else "simulate -> NOT executed: " + ", ".join(report.failed)])


def run_simulate_command(args) -> int:
    """``lietraj simulate``: a table of the figures and the verdict last (or the report as JSON); exit 0 executed,
    5 not executed, 2 bad input (:data:`~lietraj.verdicts.SIMULATE_EXITS`)."""
    from .io import load_trajectory
    from .preflight import check_output_dir, replace_into
    from .sim import simulate
    from .sim.control import PD_DAMPING_RATIO

    damping = PD_DAMPING_RATIO if args.damping is None else args.damping
    controller = args.controller or DEFAULT_CONTROLLER
    result = load_trajectory(args.trajectory)
    for flag, path in (("--png", args.png), ("--html", args.html)):  # before the simulation
        if path is not None:
            if path.is_dir():
                raise ValueError(f"{flag} {path} is a folder; give a file")
            check_output_dir(path.parent)
    if args.trials is not None:
        return run_trials_command(args, result, dict(controller=controller, frequency_hz=args.frequency, damping_ratio=damping, dt=args.dt))
    report = simulate(result, controller=controller, frequency_hz=args.frequency, damping_ratio=damping, dt=args.dt)
    if args.png:
        from .viz.plots import plot_simulation

        replace_into(args.png, lambda path: plot_simulation(result, report, path))  # whole or not at all
    if args.html:
        from .viz import write_html

        replace_into(args.html, lambda path: write_html(result, path, simulated=report))
    for path in (args.png, args.html):
        if path and not args.json:  # the JSON alone on standard output
            print(f"wrote {path}")
    if args.json:
        print(json.dumps(report.summary(), indent=1))
    else:
        pd = f"PD at {'its default' if args.frequency is None else f'{args.frequency:g} Hz'}, damping ratio {damping:g}"
        feedback = {"lqr": "gains from MuJoCo's linearisation along the plan",
                    "lqr-balance": "the LQR's gains, then the balance controller's PD at its default"}.get(report.controller, pd)
        print(f"{args.trajectory}: controller every {args.dt * 1e3:g} ms, MuJoCo every {report.figures['dt_s'] / report.figures['substeps'] * 1e3:g} ms, "
              f"{report.controller or controller} controller, {feedback}")
        print(format_report(report))
    return 0 if report.executed else 5



def run_trials_command(args, result, options: dict) -> int:
    """``lietraj simulate --trials N``: a line per trial (its push, verdict, first failure, final error) and the
    share executed; exit 0 when at least :data:`~lietraj.sim.trials.TRIALS_PASS_SHARE` of them execute, else 5."""
    from .sim.trials import TRIALS_PASS_SHARE, run_trials

    if args.png or args.html:
        raise ValueError("--trials writes no plot or player: leave out --png and --html")
    reports = run_trials(result, args.trials, args.seed, **options)
    rows = [{"seed": args.seed + i, "perturbation": r.perturbation.label, "executed": r.executed, "failed": r.failed,
             "fall_reason": r.fall_reason, "final_position_m": r.figures["final_position_m"]} for i, r in enumerate(reports)]
    share = sum(r.executed for r in reports) / len(reports)
    if args.json:
        print(json.dumps({"trials": rows, "executed_share": share}, indent=1))
    else:
        for row in rows:
            verdict = "executed" if row["executed"] else "NOT executed: " + ", ".join(row["failed"])
            print(f"  seed {row['seed']:3d}  {row['perturbation']:<32} final {row['final_position_m']:.3f} m  {verdict}"
                  + (f" ({row['fall_reason']})" if row["fall_reason"] else ""))
        print(f"trials -> {sum(r.executed for r in reports)} of {len(reports)} executed ({share:.0%})")
    return 0 if share >= TRIALS_PASS_SHARE else 5
