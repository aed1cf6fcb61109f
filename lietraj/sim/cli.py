"""The ``lietraj simulate`` subcommand: its arguments and its run (MuJoCo is loaded only when it runs)."""

from __future__ import annotations

import json
from pathlib import Path

def add_simulate_parser(commands) -> None:
    """The ``simulate`` subcommand's arguments (docs/simulation.md)."""
    simulate = commands.add_parser("simulate", help="run a plan in MuJoCo under a tracking controller: executed or not (docs/simulation.md)")
    simulate.add_argument("trajectory", type=Path, help="a result .npz, or the CSV / JSON layout of docs/verification.md")
    simulate.add_argument("--frequency", type=float, default=None, metavar="HZ", help="bandwidth of the joint PD loops (default 10 Hz)")
    simulate.add_argument("--damping", type=float, default=None, metavar="RATIO", help="damping ratio of the joint PD loops (default 1)")
    simulate.add_argument("--dt", type=float, default=1e-3, metavar="S", help="the control period (default 1 ms; MuJoCo steps at a quarter of it)")
    simulate.add_argument("--json", action="store_true", help="print the report's figures as JSON")


def run_simulate_command(args) -> int:
    """``lietraj simulate``: a table of the figures and the verdict last (or the report as JSON); exit 0 executed,
    4 not executed, 2 bad input."""
    from ..io import load_trajectory
    from . import EXECUTED, simulate
    from .control import PD_DAMPING_RATIO, PD_FREQUENCY_HZ

    frequency = PD_FREQUENCY_HZ if args.frequency is None else args.frequency
    damping = PD_DAMPING_RATIO if args.damping is None else args.damping
    report = simulate(load_trajectory(args.trajectory), frequency_hz=frequency, damping_ratio=damping, dt=args.dt)
    if args.json:
        print(json.dumps(report.summary(), indent=1))
    else:
        print(f"{args.trajectory}: controller every {args.dt * 1e3:g} ms, MuJoCo every {report.figures['dt_s'] / report.figures['substeps'] * 1e3:g} ms, "
              f"joint PD at {frequency:g} Hz, damping ratio {damping:g}")
        for key, value in report.figures.items():
            limit = f"(limit {EXECUTED[key]:g})" if key in EXECUTED else ""
            print(f"  {key:<28} {value:12.4g}  {limit}")
        if report.fell:
            print(f"  fell: {report.fall_reason}")
        print("simulate -> executed" if report.executed else "simulate -> NOT executed: " + ", ".join(report.failed))
    return 0 if report.executed else 4

