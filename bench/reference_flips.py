"""The verified flips against the paper authors' flips, whole process, one after the other in one run.

    ../shared/reference/setup GIT_DIR      # once: the reference's checkout and venv (../shared/reference/README.md)
    pip install . && python bench/reference_flips.py [--pairs backflip=g1-backflip-verified ...]

For each pair, runs the reference's example (its flip, whose plan does not verify) and then
``lietraj solve TASK`` (se3, lietraj's defaults: ``DEFAULT_OPTIONS`` and the verified stop; the task's own
warm start), and prints both wall times, both Ipopt iteration counts, lietraj's verdict (its exit
code: 0 is converged, task done, verified) and the ratio lietraj / reference. Compare ratios, not the absolute times:
the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The reference's example script of each study flip.
REFERENCE_SCRIPTS = {"backflip": "humanoid_flip", "sideflip": "quad_sideflip"}
DEFAULT_PAIRS = ("backflip=g1-backflip-verified", "sideflip=go2-sideflip-verified")


def reference_root() -> Path:
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return Path(os.environ.get("LIETRAJ_REFERENCE", cache / "lietraj-reference"))


def run_reference(root: Path, script: str, work: Path) -> tuple[float, str]:
    """Whole-process wall time of the reference's example and its Ipopt iterations (from its kept log)."""
    log = work / f"{script}.ipopt"
    env = {**os.environ, "REFBASE_KEEP_IPOPT_LOG": str(log), "PYTHONPATH": f"src:{root / 'shim'}"}
    started = time.perf_counter()
    subprocess.run([str(root / "venv/bin/python"), f"src/examples/agile_exps/{script}.py"], cwd=root / "se3_trajopt",
                   env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=1800, check=False)
    wall = time.perf_counter() - started
    found = re.findall(r"Number of Iterations.*?(\d+)\s*$", log.read_text(errors="replace"), re.M) if log.exists() else []
    return wall, found[-1] if found else "?"


def run_lietraj(task: str, work: Path) -> tuple[float, str, int]:
    """Whole-process wall time of ``lietraj solve TASK``, its iterations and its exit code."""
    out = work / task
    started = time.perf_counter()
    code = subprocess.run([sys.executable, "-m", "lietraj.cli", "solve", task, "--out", str(out), "--no-viz", "--quiet"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=3600, check=False).returncode
    wall = time.perf_counter() - started
    summary = out / "summary.json"
    iterations = str(json.loads(summary.read_text())["iterations"]) if summary.exists() else "?"
    return wall, iterations, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", nargs="+", default=list(DEFAULT_PAIRS), metavar="REFERENCE=TASK",
                        help=f"reference flip (one of {', '.join(REFERENCE_SCRIPTS)}) = lietraj task")
    args = parser.parse_args()
    root = reference_root()
    if not (root / "venv/bin/python").exists():
        print(f"no reference at {root}: run ../shared/reference/setup GIT_DIR first", file=sys.stderr)
        return 2
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}, python bench/reference_flips.py --pairs {' '.join(args.pairs)}")
    print(f"{'reference':<10} {'ref s':>7} {'ref it':>7} | {'lietraj task':<24} {'ours s':>7} {'ours it':>7} {'exit':>4} | ratio")
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        for pair in args.pairs:
            reference, task = pair.split("=", 1)
            ref_wall, ref_iterations = run_reference(root, REFERENCE_SCRIPTS[reference], work)
            wall, iterations, code = run_lietraj(task, work)
            print(f"{reference:<10} {ref_wall:7.1f} {ref_iterations:>7} | {task:<24} {wall:7.1f} {iterations:>7} {code:>4} | "
                  f"{wall / ref_wall:5.2f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
