"""Is a verification failure the grid's? Solve a study task at its own step and at a finer one, se3,
the study's settings, and print the verifier's failed checks and the figures beyond the grid.

    python bench/finer_grid.py big-jump backflip [--factor 2] [--dynamics average] [--set w_a=1e-4 ...]

The finer task is the task with h divided by --factor (``run_task(h=...)``, as ``lietraj solve --h``:
the force-rate bound keeps its value per second; before 2026-12-15 this script kept it per node,
docs/bench-finer-grid.txt says which rows). ``--dynamics`` replaces the file's node dynamics;
``--set KEY=VALUE`` replaces (or adds) a top-level key of the task file, in TOML.
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

from lietraj.problem import DYNAMICS_FORMS
from lietraj.run import run_task
from lietraj.tasks import task_path

FIGURES = ("linear_momentum", "angular_momentum", "com_acceleration", "ballistic_flight", "rollout_base_position",
           "rollout_base_rotation", "rollout_contact_points")


def with_keys(text: str, keys: dict[str, str]) -> str:
    """A task file's text with these top-level keys set (replaced where present, else added at the top)."""
    for key, value in keys.items():
        line = f"{key} = {value}"
        text, found = re.subn(rf"^{re.escape(key)} = .*$", line, text, count=1, flags=re.M)
        if not found:
            text = line + "\n" + text
    return text


def variant_task(task: str, keys: dict[str, str], folder: Path) -> tuple[Path, float]:
    """The task file with ``keys`` set (itself if none), and its step."""
    path = task_path(task)
    text = with_keys(path.read_text(), keys)
    if keys:
        path = folder / f"{task}.toml"
        path.write_text(text)
    return path, float(re.search(r"^h = ([0-9.eE+-]+)", text, re.M).group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="+")
    parser.add_argument("--factor", type=float, default=2.0)
    parser.add_argument("--dynamics", choices=list(DYNAMICS_FORMS), default=None)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a top-level task key, TOML value")
    args = parser.parse_args()
    keys = dict(item.split("=", 1) for item in args.set)
    print(f"{'task':<22} {'conv.':>5} {'iter.':>5} {'done':>5} {'verified':>8}  " + "  ".join(f"{f:>22}" for f in FIGURES))
    with tempfile.TemporaryDirectory() as folder:
        for task in args.tasks:
            path, h = variant_task(task, keys, Path(folder))
            for step in (h, h / args.factor):
                r = run_task(path, dynamics=args.dynamics, h=step)
                print(f"{f'{task}-h{step:g}':<22} {str(r.converged):>5} {r.iterations:>5} {str(r.task_done):>5} {str(r.verify['passed']):>8}  "
                      + "  ".join(f"{r.verify[f]:>22.3g}" for f in FIGURES), flush=True)


if __name__ == "__main__":
    main()
