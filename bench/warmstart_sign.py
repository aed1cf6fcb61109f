"""The quaternion warm start's sign on the flips: each node on the hemisphere w >= 0 against the sign kept
continuous along the orientation hint (lietraj.warmstart.QUATERNION_SIGNS), for quat1, quat2 and quat3,
with the study's formulation and Ipopt settings.

    python bench/warmstart_sign.py [TASK ...]     # default: backflip sideflip

Prints one line per run: converged, iterations, task done, the flip angle, wall time.
"""

from __future__ import annotations

import math
import sys

from lietraj.run import run_task


def main(tasks: list[str]) -> None:
    print(f"{'task':<9} {'repr.':<6} {'sign':<11} {'converged':>9} {'iter.':>6} {'done':>5} {'flip deg':>9} {'wall s':>7}")
    for task in tasks:
        for rep in ("quat1", "quat2", "quat3"):
            for sign in ("hemisphere", "continuous"):
                r = run_task(task, rep, quaternion_sign=sign)
                flip = "–" if r.flip_angle_rad is None else f"{math.degrees(r.flip_angle_rad):.0f}"
                print(f"{task:<9} {rep:<6} {sign:<11} {str(r.converged):>9} {r.iterations:>6} {str(r.task_done):>5} {flip:>9} "
                      f"{r.wall_time_s:7.1f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["backflip", "sideflip"])
