"""The measurements of docs/guide/own-robot.md: `lietraj init`'s first hop with one key changed at a time.

For each robot (an installed one, by `lietraj robots`' name), init's task file is written to a temporary
folder, then solved and, when it converges, run in MuJoCo under the default controller, once per variant:
the step h, the phase durations, the target, the costs and the force-rate bound (per second, in shares of
the weight on a foot), and, for a robot whose URDF has placeholder limits, `[joint_limits]` of 2.7 N m and
30 rad/s (the ODRI actuators'). One line per run:

    python bench/own_robot_choices.py anymal_c_simple solo12 [--variants base h0.05 wa1e-6 ...]

Columns: iterations, converged, verified, executed; peak force and peak force change per second (not at a
touchdown), both over the weight on a foot; peak torque over its limit; peak joint speed over its limit.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

import lietraj
from lietraj.robot_init import HOP_FORCE_RATE, HOP_STEP, PLACEHOLDER_LIMIT, init_task, installed_robot
from lietraj.robots import GRAVITY, urdf_model
from lietraj.sim import simulate

LIMITS = '\n[joint_limits]\n"*" = { effort = 2.7, velocity = 30.0 }\n'


def variants() -> dict[str, dict]:
    """Each variant's changes to init's file: a step h, a force rate per second (None: no bound), w_a, a
    torque rate (1/s; default none, as init's file had before it wrote one), text replacements, and whether it
    adds :data:`LIMITS`."""
    table = {"base": {}, "h0.05": {"h": 0.05}, "h0.0125": {"h": 0.0125},
             "flight0.1": {"replace": {"duration = 0.15 ": "duration = 0.1 "}},
             "flight0.2": {"replace": {"duration = 0.15 ": "duration = 0.2 "}},
             "stances0.2": {"replace": {"duration = 0.3 ": "duration = 0.2 "}},
             "target0.2": {"replace": {"target_displacement = [0.1,": "target_displacement = [0.2,"}},
             "wq1e-3": {"replace": {"w_q = 0.0 ": "w_q = 1e-3 "}},
             "limits": {"limits": True}, "limits-h0.05": {"limits": True, "h": 0.05},
             "limits-h0.0125": {"limits": True, "h": 0.0125}}
    for w_a in (0.0, 1e-6, 1e-4):
        for rate in (None, 10.0, 20.0, 40.0, 80.0):
            table[f"wa{w_a:g}-rate{rate or 'none'}"] = {"w_a": w_a, "rate": rate}
    return table


def task_text(robot: str, folder: Path, change: dict) -> tuple[str, float]:
    """init's file for ``robot`` with ``change`` applied, and the weight on a foot (N)."""
    installed = installed_robot(robot)
    text = init_task(installed.urdf, folder / "hop.toml", robot)
    share = pin.computeTotalMass(urdf_model(installed.urdf)) * GRAVITY / len(installed.feet)
    h = change.get("h", HOP_STEP)
    rate = change.get("rate", HOP_FORCE_RATE)
    text = re.sub(r"^h = .*$", f"h = {h}", text, flags=re.M)
    text = re.sub(r"^w_a = .*$", f"w_a = {change.get('w_a', 0.0)}", text, flags=re.M)
    text = re.sub(r"^force_rate = .*$", "" if rate is None else f"force_rate = {rate * share * h}", text, flags=re.M)
    torque_rate = change.get("torque_rate")  # none unless a variant sets one: the guide's runs had none
    text = re.sub(r"^torque_rate = .*$", "" if torque_rate is None else f"torque_rate = {torque_rate}", text, flags=re.M)
    for old, new in change.get("replace", {}).items():
        if old not in text:
            raise ValueError(f"{robot}: no {old!r} in init's file")
        text = text.replace(old, new)
    return text + (LIMITS if change.get("limits") else ""), share


def measure(robot: str, name: str, change: dict) -> str:
    """One run's line."""
    with tempfile.TemporaryDirectory() as folder:
        text, share = task_text(robot, Path(folder), change)
        path = Path(folder) / f"{robot}-{name}.toml"
        path.write_text(text)
        problem = lietraj.load_problem(path)
        result = lietraj.solve(problem)
    rates = np.abs(np.diff(result.forces, axis=0)).max(axis=2) / np.diff(result.times)[:, None]
    torque = np.abs(result.tau) / problem.robot.model.effortLimit[6:]
    line = (f"{robot:<16} {name:<18} {result.iterations:4d} {'yes' if result.converged else 'no':>9} "
            f"{'yes' if result.verify.get('passed') else 'no':>8} ")
    executed, speed = "-", float("nan")
    if result.converged:
        report = simulate(result)
        executed, speed = ("yes" if report.executed else "no: " + ",".join(report.failed)), report.figures["joint_speed_ratio"]
    return (line + f"{result.forces[..., 2].max() / share:6.2f} {rates[result.in_contact[:-1]].max() / share:7.1f} "
            f"{torque.max():6.2f} {speed:6.2f}  {executed}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("robots", nargs="+", help="installed robots (lietraj robots)")
    parser.add_argument("--variants", nargs="+", default=None, help="the variants to run (default: all)")
    args = parser.parse_args(argv)
    table = variants()
    chosen = args.variants or list(table)
    unknown = [v for v in chosen if v not in table]
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {', '.join(table)}")
    print(f"{'robot':<16} {'variant':<18} {'iter':>4} {'converged':>9} {'verified':>8} {'force':>6} {'rate/s':>7} "
          f"{'torque':>6} {'speed':>6}  executed", flush=True)
    for robot in args.robots:
        placeholders = urdf_model(installed_robot(robot).urdf).effortLimit[6:].max() >= PLACEHOLDER_LIMIT
        for name in chosen:
            if table[name].get("limits") and not placeholders:
                continue  # the URDF's limits are an actuator's already
            print(measure(robot, name, table[name]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
