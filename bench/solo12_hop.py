"""The Solo-12 hop of issue 12: example-robot-data's solo12.urdf through lietraj.custom_robot, stock limits.

All four feet 0.5 s, flight 0.3 s, all four feet 0.5 s at h = 0.02 s, target +0.2 m in x, se3, the
study's Ipopt settings, no cost weights and no force-rate bound unless given. Writes the result
(default runs/solo12-hop.npz) and prints the verifier's verdict; `lietraj verify runs/solo12-hop.npz`
re-checks the file (the robot is rebuilt from the URDF path and contact frames the file keeps).

    python bench/solo12_hop.py [--out OUT.npz] [--force-rate N] [--w-q W] [--w-a W] [--max-iter N]

Measured on 2026-12-15 (docs/verification.md), with lietraj's default average dynamics: as given,
converged in 82 iterations, "task done", the base 2.8 m up during the 0.3 s flight, joints at 257
rad/s, rejected on 9 checks; --force-rate 100: 50 iterations, the base 2.3 m up, rejected on the
same 9; --w-a 1e-4: 192 iterations, the base 0.13 m up, every check passed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import lietraj
from lietraj import ContactPoint, Phase
from lietraj.io import save_result
from lietraj.robots import robots_directory
from lietraj.verify import task_outcome

FEET = ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")


def solo12() -> lietraj.Robot:
    """Solo-12, SRDF "standing" pose with the base lowered until the feet touch z = 0, point feet."""
    root = robots_directory() / "solo_description"
    urdf = root / "robots/solo12.urdf"
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(model, str(root / "srdf/solo.srdf"), False)
    q = np.array(model.referenceConfigurations["standing"])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    q[2] -= min(data.oMf[model.getFrameId(foot)].translation[2] for foot in FEET)
    groups = {foot: [ContactPoint(f"{foot}_contact", foot, (0.0, 0.0, 0.0))] for foot in FEET}
    return lietraj.custom_robot("solo12", urdf, q, groups, package_dir=robots_directory().parent.parent, ground_groups=FEET)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/solo12-hop.npz"))
    parser.add_argument("--force-rate", type=float, default=None)
    parser.add_argument("--w-q", type=float, default=0.0)
    parser.add_argument("--w-a", type=float, default=0.0)
    parser.add_argument("--max-iter", type=int, default=200)
    args = parser.parse_args(argv)
    out = args.out
    robot = solo12()
    limits = robot.model
    print(f"stock limits: velocity {limits.velocityLimit[6:].max():g} rad/s, effort {limits.effortLimit[6:].max():g} N m, "
          f"position +-{limits.upperPositionLimit[7:].max():g} rad")
    phases = [Phase(FEET, 0.5), Phase((), 0.3), Phase(FEET, 0.5)]
    problem = lietraj.build_problem(robot, "se3", phases, h=0.02, target=lietraj.Target((0.2, 0.0, 0.0)),
                                    costs=lietraj.Costs(w_q=args.w_q, w_a=args.w_a), name="solo12-hop",
                                    force_rate=args.force_rate)
    result = lietraj.solve(problem, max_iter=args.max_iter)
    result.task_done, result.flip_angle_rad, result.inverted_fraction = task_outcome(result, problem)
    result.verify = lietraj.verify(result, robot)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_result(result, out)
    flight = ~result.in_contact.any(axis=1)
    rise = result.q[flight, 2].max() - result.q[0, 2]
    print(f"{result.message} ({result.iterations} iterations); task done {result.task_done}")
    print(f"flight: base rises {rise:.3f} m, joint speeds up to {np.abs(result.v[:, 6:]).max():.1f} rad/s")
    print(f"verify: {'passed' if result.verify['passed'] else 'FAILED ' + ', '.join(result.verify.get('failed', []))}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
