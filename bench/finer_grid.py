"""Is a verification failure the grid's? Solve a study task at its own step and at a finer one, se3,
the study's settings, and print the verifier's failed checks and the figures beyond the grid.

    python bench/finer_grid.py big-jump backflip [--factor 2]

The finer task is the task file with h divided by --factor (written next to the run's outputs),
everything else the same (the force-rate bound stays per node).
"""

from __future__ import annotations

import argparse
import re
import tempfile
from pathlib import Path

from lietraj.run import run_task
from lietraj.tasks import task_path

FIGURES = ("linear_momentum", "angular_momentum", "com_acceleration", "ballistic_flight", "rollout_base_position", "rollout_com")


def finer_task(task: str, factor: float, folder: Path) -> Path:
    """The task file with its step h divided by ``factor``."""
    text = task_path(task).read_text()
    h = float(re.search(r"^h = ([0-9.eE+-]+)", text, re.M).group(1))
    path = folder / f"{task}-h{h / factor:g}.toml"
    path.write_text(re.sub(r"^h = .*$", f"h = {h / factor!r}", text, count=1, flags=re.M))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks", nargs="+")
    parser.add_argument("--factor", type=float, default=2.0)
    args = parser.parse_args()
    print(f"{'task':<22} {'conv.':>5} {'iter.':>5} {'done':>5} {'verified':>8}  " + "  ".join(f"{f:>22}" for f in FIGURES))
    with tempfile.TemporaryDirectory() as folder:
        for task in args.tasks:
            for path in (task, finer_task(task, args.factor, Path(folder))):
                r = run_task(path)
                name = Path(path).stem
                print(f"{name:<22} {str(r.converged):>5} {r.iterations:>5} {str(r.task_done):>5} {str(r.verify['passed']):>8}  "
                      + "  ".join(f"{r.verify[f]:>22.3g}" for f in FIGURES), flush=True)


if __name__ == "__main__":
    main()
