r"""Every solved example run in MuJoCo under each controller: executed or not, and its figures.

For every ``result.npz`` under FOLDER (each beside its ``summary.json``, as ``lietraj solve --out``
writes them) it runs ``lietraj.sim.run.simulate(result, controller=C)`` for each controller C
(default balance, then track) and measures the verdict (executed, fell and why) and the report's
figures: the base's position and rotation error at the plan's end, the largest contact-timing gap
(inf: a planned event never happened), the unplanned contact events, the share of control steps
with a clipped torque, the largest joint speed averaged over 10 ms as a multiple of its velocity
limit (MuJoCo has none; "executed" allows 1.2), and the simulation's wall time. It prints one Markdown table, each cell
"balance / track" (docs/simulation.md, "Under the balance controller"); a simulation that stops
with a ValueError (a terrain it refuses, a diverged state) is reported as "error" in its executed
cell and its message in its fell cell. The solve exit is ``lietraj solve``'s, read from summary.json.

The examples' table (each shipped task solved with ``lietraj solve TASK --no-viz --out
runs/examples/TASK``, walk, hopscotch and big-jump also with ``--dynamics average``):

    python bench/simulate_examples.py runs/examples --jobs 2 --json runs/examples/table.json \
        > runs/examples/table.md

``wall s`` is each ``simulate`` call's (not the loading); with --jobs 2 on a 2-core machine two run side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

from lietraj.io import load_result
from lietraj.sim import CONTROLLERS
from lietraj.sim.run import simulate
from lietraj.solve_cli import solve_exit

COLUMNS = ("task", "robot", "dynamics", "solve exit", "executed", "position m", "rotation rad", "timing s", "touches",
           "clipped", "speed x limit", "fell", "wall s")


def run_one(path: Path, controller: str) -> dict[str, Any]:
    """One simulation of the result at ``path``: its verdict, figures and wall time, or its ValueError's message."""
    result = load_result(path)
    start = time.perf_counter()
    try:
        report = simulate(result, controller=controller)
        run = {"executed": report.executed, "fell": report.fell, "fall_reason": report.fall_reason, "failed": report.failed,
               "limit_reasons": report.limit_reasons, **report.figures}
    except ValueError as error:
        run = {"error": str(error)}
    run["wall_s"] = time.perf_counter() - start
    print(f"{path.parent.name} {controller}: {run.get('error') or run['failed'] or 'executed'} ({run['wall_s']:.0f} s)", file=sys.stderr)
    return run


def number(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` decimals; inf as inf and an exact zero as 0."""
    return "inf" if math.isinf(value) else "0" if value == 0 else f"{value:.{digits}f}"


def cell(runs: list[dict[str, Any]], show: Callable[[dict[str, Any]], str]) -> str:
    """The runs' values, " / " between them (blank where a run errored)."""
    return " / ".join("" if "error" in run else show(run) for run in runs)


def executed(run: dict[str, Any]) -> str:
    """**yes** (executed), no, or error."""
    return "error" if "error" in run else "**yes**" if run["executed"] else "no"


def fell_cell(runs: list[dict[str, Any]]) -> str:
    """Each run's fall reason or error (blank if it stood); a reason after the first drops their common
    text before " at " ("a shin on the ground at 1.85 s / at 1.39 s")."""
    texts = [f"error: {run['error']}" if "error" in run else run["fall_reason"] or "" for run in runs]
    if not any(texts):
        return ""
    first = texts[0].rpartition(" at ")[0]
    return " / ".join(texts[:1] + [text[len(first) + 1:] if first and text.rpartition(" at ")[0] == first else text
                                   for text in texts[1:]])


def row(record: dict[str, Any]) -> str:
    """One Markdown table row of a solved example and its simulations."""
    runs = list(record["runs"].values())
    cells = [record["task"], record["robot"], record["dynamics"], str(record["solve_exit"]),
             " / ".join(map(executed, runs)),
             cell(runs, lambda run: number(run["final_position_m"])),
             cell(runs, lambda run: number(run["final_rotation_rad"])),
             cell(runs, lambda run: number(run["contact_timing_s"])),
             cell(runs, lambda run: str(run["unplanned_contact_events"])),
             cell(runs, lambda run: number(run["clipped_step_fraction"], 2)),
             cell(runs, lambda run: number(run["joint_speed_ratio"], 2)),
             fell_cell(runs),
             " / ".join(f"{run['wall_s']:.0f}" for run in runs)]
    return "| " + " | ".join(text.strip() for text in cells) + " |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="The table goes to standard output, a line per simulation as it ends to standard error.")
    parser.add_argument("folder", type=Path, help="searched recursively for result.npz files, each beside its summary.json")
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=["balance", "track"],
                        help="the controllers, in the cells' order (default: balance track)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N", help="simulations run in N parallel processes (default 1)")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                        help="also write every run's verdict and raw figures to FILE (inf as Infinity, as Python's json writes it)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    paths = sorted(args.folder.rglob("result.npz"))
    if not paths:
        parser.error(f"no result.npz under {args.folder}")
    jobs = [(path, controller) for path in paths for controller in args.controllers]
    with ProcessPoolExecutor(args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        runs = list(pool.map(run_one, *zip(*jobs)))
    width = len(args.controllers)
    records = []
    for k, path in enumerate(paths):
        summary = json.loads((path.parent / "summary.json").read_text())
        records.append({"path": str(path), "task": summary["task"], "robot": summary["robot"], "dynamics": summary["dynamics"],
                        "solve_exit": solve_exit(SimpleNamespace(**summary))[0],
                        "runs": dict(zip(args.controllers, runs[k * width:(k + 1) * width]))})
    print(f"Each cell pair is {' / '.join(args.controllers)}.\n")
    print("| " + " | ".join(COLUMNS) + " |\n|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---|---:|")
    print("\n".join(map(row, records)))
    if args.json:
        args.json.write_text(json.dumps(records, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
