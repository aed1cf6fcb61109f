"""``lietraj check TASK``: a task file read and its problem built without a solve, its NLP's size and its warnings.

Everything ``lietraj solve`` checks before Ipopt's first iteration is checked here (an error is a
ValueError: exit 2), and the transcription is built (the layout and the Jacobian's pattern; no Ipopt,
no evaluation) for its size. A warning is a value that is valid but likely a mistake: an angle in degrees.
"""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .preflight import check_boundaries
from .tasks import load_problem, read_task
from .transcription import Transcription

#: rad: an angle larger than this in size is taken for degrees. No orientation needs more than a turn
#: (a target's is the same a turn less), and every whole number of degrees above 6 is beyond it.
FULL_TURN = 2 * np.pi


def check_task(task: str | Path, representation: str = "se3") -> dict[str, Any]:
    """The task's problem built as ``lietraj solve`` builds it (ValueError on bad input): its size (nodes,
    variables, constraint rows, in all and by kind, Jacobian non-zeros) and :func:`angle_warnings`."""
    spec = read_task(task)
    problem = load_problem(task, representation)
    check_boundaries(problem)
    transcription = Transcription(problem)
    raw = tomllib.loads(spec.path.read_text())
    return {"task": spec.name, "path": str(spec.path), "robot": spec.robot_name, "representation": problem.representation.name,
            "nodes": problem.n_nodes, "variables": transcription.n_variables, "constraint_rows": transcription.n_constraints,
            "jacobian_nonzeros": transcription.pattern.nnz,
            "rows": {kind: int(rows.size) for kind, rows in transcription.layout.rows.items() if rows.size},
            "warnings": angle_warnings(raw, problem.robot.model)}


def angle_warnings(raw: dict[str, Any], model: pin.Model) -> list[str]:
    """One line for each angle of a task file's TOML (``raw``) beyond :data:`FULL_TURN` in size, likely in
    degrees: ``target_yaw``, ``target_rpy``, ``orientation_hint.angle``, and the ``[joint_limits]``
    positions of revolute joints (``model``'s joints that each key matches)."""
    angles = [("target_yaw", raw.get("target_yaw"))]
    angles += [(f"target_rpy[{i}]", value) for i, value in enumerate(raw.get("target_rpy") or [])]
    angles.append(("orientation_hint.angle", (raw.get("orientation_hint") or {}).get("angle")))
    joints = list(model.names[2:])
    for key, limits in (raw.get("joint_limits") or {}).items():
        revolute = any(not model.joints[model.getJointId(joint)].shortname().startswith("JointModelP")
                       for joint in fnmatch.filter(joints, key))
        angles += [(f"joint_limits.{key}.{end}", limits.get(end)) for end in ("lower", "upper") if revolute]
    return [f"{key} = {value:g} rad is {abs(value) / FULL_TURN:.1f} turns: in degrees? ({value:g} deg = {np.radians(value):.4f} rad)"
            for key, value in angles
            if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > FULL_TURN]


def format_check(record: dict[str, Any]) -> str:
    """:func:`check_task`'s record as the lines ``lietraj check`` prints (the verdict line apart)."""
    rows = ", ".join(f"{kind} {count}" for kind, count in record["rows"].items())
    lines = [f"{record['path']}: robot {record['robot']}, {record['representation']}",
             f"size: {record['nodes']} nodes, {record['variables']} variables, {record['constraint_rows']} constraint rows, "
             f"{record['jacobian_nonzeros']} Jacobian non-zeros",
             f"rows: {rows}"]
    return "\n".join(lines + [f"warning: {warning}" for warning in record["warnings"]])
