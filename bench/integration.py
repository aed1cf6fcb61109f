"""The trapezoidal integration against semi-implicit Euler with steps per phase, on the verified flips.

    python bench/integration.py [--tasks go2-sideflip-verified ...] [--uniform 0.04 ...]

For each task: the shipped file (its own formulation: the average dynamics under Euler, a step per
phase); the same file under ``dynamics = "node"``, ``integration = "trapezoid"`` (the trapezoid needs
the node dynamics) at the same steps; and the trapezoid on a uniform step (``--uniform``, one per task:
every phase's own step removed). One run each, in this process, one after the other, lietraj's default
Ipopt settings, as ``lietraj solve NAME`` runs them. Prints one JSON line per run (nodes, iterations,
wall time, the load average before the run, converged, task done, verified, failed checks and the
verifier's figures beyond the grid), then a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this source tree's lietraj, not an installed one

from finer_grid import FIGURES, with_keys  # noqa: E402

from lietraj.run import run_task  # noqa: E402
from lietraj.tasks import task_path  # noqa: E402

TASKS = ("go2-sideflip-verified", "solo12-backflip-verified", "g1-backflip-verified")
#: Each task's uniform step for the trapezoid, s: coarser than its flight's own (every phase a multiple of it).
UNIFORM = {"go2-sideflip-verified": 0.04, "solo12-backflip-verified": 0.025, "g1-backflip-verified": 0.025}
TRAPEZOID = {"dynamics": '"node"', "integration": '"trapezoid"'}
SHOWN = ("angular_momentum", "linear_momentum", "com_acceleration", "rollout_base_position", "rollout_base_rotation")


def uniform_text(text: str, h: float) -> str:
    """The task file's text with every phase's own step removed and the task's step ``h`` (a [flip]'s too)."""
    head, _, phases = text.partition("[[phases]]")
    phases = re.sub(r"^h = .*\n", "", phases, flags=re.M).replace("[flip]\n", f"[flip]\nflight_step = {h!r}\naround_steps = []\n")
    return with_keys(head, {"h": repr(h)}) + "[[phases]]" + phases


def variants(task: str, uniform: float, folder: Path) -> list[tuple[str, Path]]:
    """(label, task file) of the three runs of a task."""
    text = task_path(task).read_text()
    out = [("shipped (euler, average, steps per phase)", task_path(task))]
    for label, changed in (("trapezoid, node, steps per phase", with_keys(text, TRAPEZOID)),
                           (f"trapezoid, node, uniform h = {uniform:g}", with_keys(uniform_text(text, uniform), TRAPEZOID))):
        path = folder / f"{task}-{len(out)}.toml"
        path.write_text(changed)
        out.append((label, path))
    return out


def run(task: str, label: str, path: Path) -> dict:
    load = os.getloadavg()[0]
    result = run_task(path, "se3")
    report = result.verify
    return {"task": task, "variant": label, "nodes": result.n_nodes, "iterations": result.iterations,
            "wall_time_s": round(result.wall_time_s, 1), "load_before": round(load, 2), "converged": result.converged,
            "task_done": result.task_done, "verified": report["passed"], "failed": report["failed"],
            **{key: report[key] for key in FIGURES}, "drift_position_m": report["drift_position_m"],
            "drift_rotation_rad": report["drift_rotation_rad"]}


def table(rows: list[dict]) -> str:
    def yes(value):
        return "yes" if value else "no"

    lines = ["| task | variant | nodes | iterations | wall s (load) | converged | done | verified | "
             + " | ".join(SHOWN) + " | failed |", "|---|---|---:|---:|---:|---|---|---|" + "---:|" * len(SHOWN) + "---|"]
    for r in rows:
        figures = " | ".join(f"{r[key]:.3g}" for key in SHOWN)
        lines.append(f"| {r['task']} | {r['variant']} | {r['nodes']} | {r['iterations']} | {r['wall_time_s']:.0f} ({r['load_before']:.1f}) | "
                     f"{yes(r['converged'])} | {yes(r['task_done'])} | {yes(r['verified'])} | {figures} | {', '.join(r['failed']) or '-'} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--uniform", nargs="+", type=float, default=None, help="the trapezoid's uniform step per task")
    args = parser.parse_args()
    steps = args.uniform or [UNIFORM[task] for task in args.tasks]
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for task, uniform in zip(args.tasks, steps):
            for label, path in variants(task, uniform, Path(folder)):
                rows.append(run(task, label, path))
                print(json.dumps(rows[-1]), flush=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
