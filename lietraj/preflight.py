"""Bad input stopped before a solve: output folder, Ipopt options, boundary poses.

Each check raises ValueError with one line naming what is wrong; ``lietraj solve``
turns it into exit code 2 before Ipopt's first iteration.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .problem import Problem

#: How far below the ground (m) a body point of the start or target may be: the verifier's tolerance.
GROUND_TOLERANCE = 1e-4


def check_output_dir(out: Path) -> None:
    """Create ``out`` if needed and make sure a file can be written in it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".lietraj-probe-"):
            pass
    except OSError as error:
        raise ValueError(f"cannot write the outputs to {out}: {error.strerror or error}") from None


def check_ipopt_options(options: dict[str, Any]) -> None:
    """Every option known to Ipopt and its value valid, tried on a one-variable problem."""
    import cyipopt

    class _Tiny:
        def objective(self, x):
            return float(x[0] ** 2)

        def gradient(self, x):
            return 2 * x

    for key, value in options.items():
        if key == "max_iter" and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"Ipopt option max_iter must be an integer >= 1, got {value!r}")
        tiny = cyipopt.Problem(n=1, m=0, problem_obj=_Tiny(), lb=[-1.0], ub=[1.0])
        try:
            with _quiet_stdout():  # Ipopt explains a rejected option at length on the C stdout
                tiny.add_option(key, value)
        except (TypeError, ValueError):
            raise ValueError(f"Ipopt rejects option {key} = {value!r}: unknown option or invalid value") from None


@contextlib.contextmanager
def _quiet_stdout():
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def parse_ipopt_option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` -> (key, int, float or string value)."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ValueError(f"an Ipopt option is KEY=VALUE, got {text!r}")
    for kind in (int, float):
        try:
            return key.strip(), kind(value)
        except ValueError:
            pass
    return key.strip(), value.strip()


def check_boundaries(problem: Problem) -> None:
    """The start and target poses keep every contact point and joint origin above the ground (the terrain)."""
    robot = problem.robot
    model = robot.model
    data = model.createData()
    for what, q in (("start", problem.start_q), ("target", problem.target_q)):
        pin.framesForwardKinematics(model, data, q)
        points = {model.names[j]: data.oMi[j].translation for j in range(1, model.njoints)}
        points |= {p: data.oMf[robot.frame_id(p)].translation for p in robot.contact_points}
        positions = np.array(list(points.values()))
        heights = positions[:, 2] - problem.terrain.height(positions[:, :2])[0]
        lowest = int(np.argmin(heights))
        if heights[lowest] < -GROUND_TOLERANCE:
            raise ValueError(f"the {what} pose puts {list(points)[lowest]} {-heights[lowest]:.3f} m below the ground")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"the {what} pose is not finite")


def replace_into(path: Path, write) -> Path:
    """Call ``write(temporary path)`` and move the file onto ``path`` only once it is complete."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
