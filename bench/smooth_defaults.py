r"""Smooth by default? The example tasks solved and run in MuJoCo as shipped and with rate bounds added.

    python bench/smooth_defaults.py OUT [--tasks FILE ...] [--variants shipped smooth torque]
                                        [--torque-rate 10] [--force-shares 40]

For each task file (default: the shipped examples that are not the study's, and ``lietraj init``'s hop
for ANYmal C, written to OUT/anymal_c_simple-hop.toml; docs/bench-smooth.txt's runs were made before init
wrote its ``torque_rate``, so its ``shipped`` hop had none) and each variant, the file is copied to
OUT/VARIANT/ with top-level keys added, and solved with ``nice lietraj solve FILE --simulate --no-viz
--quiet`` (one at a time). Variants: ``shipped`` (as it is), ``torque`` (``torque_rate`` added, 1/s) and
``smooth`` (``torque_rate`` and, where the file has none, ``force_rate``: ``--force-shares`` times a
contact point's share of the weight, m g / points, per second, as ``lietraj init`` writes it). A file's
own key is never replaced. It prints one Markdown row per run: solve exit, iterations, converged, verified,
executed, and the plan's largest rates from the verifier's figures: torque rate in effort limits per
second, force rate in shares of the weight per second (m g / points).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this source tree's lietraj, not an installed one

from lietraj.tasks import load_problem, problems_directory

EXAMPLES = ("g1-hop", "go2-gap-jump", "solo12-turn", "talos-box-jump", "g1-stairs")
VARIANTS = ("shipped", "torque", "smooth")


def init_hop(out: Path) -> Path:
    """``lietraj init``'s hop for ANYmal C (the robot of issue 34's push-off), written into ``out``."""
    path = out / "anymal_c_simple-hop.toml"
    subprocess.run([sys.executable, "-m", "lietraj.cli", "init", "--robot", "anymal_c_simple", "--out", str(path), "--force"], check=True,
                   stdout=subprocess.DEVNULL)
    return path


def variant_text(path: Path, variant: str, torque_rate: float, force_shares: float) -> str:
    """The task file's text with the variant's keys first (top-level keys go before any table)."""
    text, raw = path.read_text(), tomllib.loads(path.read_text())
    keys = []
    if variant in ("torque", "smooth") and "torque_rate" not in raw:
        keys.append(f"torque_rate = {torque_rate:g}   # bench/smooth_defaults.py: effort limits per second")
    if variant == "smooth" and "force_rate" not in raw:
        problem = load_problem(path)
        share = problem.weight / len(problem.robot.contact_points)
        keys.append(f"force_rate = {force_shares * share * problem.h:.6g}   # bench/smooth_defaults.py: {force_shares:g} shares "
                    f"({share:.4g} N) per second at h = {problem.h:g} s")
    return "\n".join(keys + [text])


def run(path: Path, out: Path) -> dict:
    """``lietraj solve`` of one file with --simulate: its exit, wall time and summary."""
    start = time.perf_counter()
    code = subprocess.run(["nice", sys.executable, "-m", "lietraj.cli", "solve", str(path), "--simulate", "--no-viz", "--quiet", "--out", str(out)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    wall = time.perf_counter() - start
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    return {"exit": code, "wall": wall, "summary": summary}


def row(name: str, variant: str, path: Path, record: dict) -> str:
    s = record["summary"]
    if not s:
        return f"| {name} | {variant} | {record['exit']} | | | | | | | {record['wall']:.0f} |"
    verify, simulation = s["verify"], s.get("simulation", {})
    problem = load_problem(path)
    share = problem.weight / len(problem.robot.contact_points)
    return (f"| {name} | {variant} | {record['exit']} | {s['iterations']} | {'yes' if s['converged'] else 'no'} | "
            f"{'yes' if verify.get('passed') else 'no'} | {'yes' if simulation.get('executed') else 'no'} | "
            f"{verify['torque_rate_share']:.3g} | {verify['force_rate'] / share:.3g} | {record['wall']:.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path)
    parser.add_argument("--tasks", nargs="*", type=Path, help="task files (default: the examples and init's hop)")
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--torque-rate", type=float, default=10.0, help="1/s, effort limits per second")
    parser.add_argument("--force-shares", type=float, default=40.0, help="shares of the weight per second")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    tasks = args.tasks or [problems_directory() / f"{name}.toml" for name in EXAMPLES] + [init_hop(args.out)]
    print(f"torque_rate {args.torque_rate:g} /s, force_rate {args.force_shares:g} shares per second where a file has none\n")
    print("| task | variant | exit | iterations | converged | verified | executed | torque rate (limits/s) | force rate (shares/s) | wall s |")
    print("|---|---|---:|---:|---|---|---|---:|---:|---:|")
    for variant in args.variants:
        for task in tasks:
            folder = args.out / variant
            folder.mkdir(exist_ok=True)
            path = folder / task.name
            path.write_text(variant_text(task, variant, args.torque_rate, args.force_shares))
            print(row(task.stem, variant, path, run(path, folder / task.stem)), flush=True)


if __name__ == "__main__":
    main()
