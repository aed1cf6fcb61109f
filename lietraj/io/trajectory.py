"""Trajectory files: the CSV and JSON layouts of docs/verification.md, which ``lietraj export`` writes and
``lietraj verify`` and ``lietraj simulate`` read (a result ``.npz`` too), for another planner's trajectories."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..result import Result
from ..urdf import installed_path, portable_path
from .results import _check_shapes, _json_default, atomic_write, load_result, robot_paths

TRAJECTORY_FORMAT = "lietraj-trajectory"

#: Metadata a trajectory file may carry (CSV: ``# key = JSON value`` lines before the header; JSON: keys).
TRAJECTORY_METADATA = ("robot", "friction_coefficient", "force_limit", "dynamics", "integration", "start_q", "target_q", "contact_frames", "robot_urdf", "robot_spec",
                       "terrain", "joint_limits")

_TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")


def _dof_names(model: pin.Model, size: str) -> list[str]:
    """Names of the joint coordinates (``size`` "nq") or velocities ("nv") after the free-flyer."""
    names = []
    for j in range(2, model.njoints):  # skip universe and the free-flyer root
        count = getattr(model.joints[j], size)
        names += [model.names[j]] if count == 1 else [f"{model.names[j]}_{i}" for i in range(count)]
    return names


def csv_header(result: Result, model: pin.Model) -> list[str]:
    """Column names for :func:`export_csv` (the layout is documented there and in docs/verification.md)."""
    joints, velocities = _dof_names(model, "nq"), _dof_names(model, "nv")
    columns = ["time"] + [f"base_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    columns += [f"q_{j}" for j in joints]
    columns += [f"v_base_{c}" for c in _TWIST] + [f"v_{j}" for j in velocities]
    columns += [f"a_base_{c}" for c in _TWIST] + [f"a_{j}" for j in velocities]
    columns += [f"tau_{j}" for j in velocities]
    columns += [f"{c}_f{axis}" for c in result.contact_names for axis in "xyz"]
    columns += [f"{c}_active" for c in result.contact_names]
    return columns


def trajectory_metadata(result: Result) -> dict[str, Any]:
    """The metadata of :data:`TRAJECTORY_METADATA` that ``result`` has (JSON-ready)."""
    meta = {"robot": result.robot}
    for key in TRAJECTORY_METADATA[1:]:
        value = getattr(result, key, None)
        if value is not None:
            meta[key] = np.asarray(value).tolist() if isinstance(value, np.ndarray) else value
    return meta


def export_csv(result: Result, path: str | os.PathLike, robot=None, relative_to: str | os.PathLike | None = None) -> Path:
    """Write the trajectory as CSV, one row per node, after ``# key = value`` metadata lines and a header row.

    Columns: ``time`` (s); base pose ``base_x, base_y, base_z`` (m) and
    ``base_qx, base_qy, base_qz, base_qw``; joint positions ``q_<joint>`` (rad
    or m); the base twist in the base frame ``v_base_vx .. v_base_wz`` and joint
    velocities ``v_<joint>``; accelerations ``a_base_*``, ``a_<joint>`` likewise;
    joint torques ``tau_<joint>`` (N m or N); world-frame contact forces
    ``<contact>_fx, _fy, _fz`` (N); the contact schedule ``<contact>_active``
    (1 in contact, 0 not). Joint names are the model's: ``robot``'s, or the study
    robot named ``result.robot``. The robot's files are named as :func:`robot_paths` writes them, relative
    to ``relative_to`` (default: the file's folder) where not in example-robot-data. :func:`load_trajectory`
    reads it back.
    """
    from ..robots import robot_of

    model = (robot or robot_of(result)).model
    if result.q.shape[1] != model.nq or result.v.shape[1] != model.nv:
        raise ValueError(
            f"result has nq={result.q.shape[1]}, nv={result.v.shape[1]} but robot {result.robot!r} "
            f"has nq={model.nq}, nv={model.nv}"
        )
    n = len(result.times)
    table = np.hstack(
        [result.times[:, None], result.q, result.v, result.a, result.tau, result.forces.reshape(n, -1),
         np.asarray(result.in_contact, dtype=float)]
    )
    lines = [f"# format = {json.dumps(TRAJECTORY_FORMAT)}"]
    meta = robot_paths(trajectory_metadata(result), Path(relative_to or Path(path).parent), portable_path)
    lines += [f"# {key} = {json.dumps(value, default=_json_default)}" for key, value in meta.items()]
    header = "\n".join(lines + [",".join(csv_header(result, model))])
    with atomic_write(path, "w") as file:
        np.savetxt(file, table, delimiter=",", header=header, comments="", fmt="%.17g")
    return Path(path)


def export_json(result: Result, path: str | os.PathLike, relative_to: str | os.PathLike | None = None) -> Path:
    """Write the trajectory as one JSON object (the layout of docs/verification.md; the robot's files as
    :func:`export_csv` names them)."""
    meta = robot_paths(trajectory_metadata(result), Path(relative_to or Path(path).parent), portable_path)
    record = {"format": TRAJECTORY_FORMAT, "format_version": 1, **meta, "contact_names": list(result.contact_names)}
    for name in ("times", "q", "v", "a", "tau", "forces", "in_contact"):
        record[name] = np.asarray(getattr(result, name)).tolist()
    with atomic_write(path, "w") as file:
        json.dump(record, file)
    return Path(path)


def trajectory_result(arrays: dict[str, Any], meta: dict[str, Any], name: str) -> Result:
    """A :class:`Result` holding a trajectory from elsewhere (no solver statistics), checked for shape."""
    times = np.asarray(arrays["times"], dtype=float)
    n = len(times)
    q, v, a, tau = (np.asarray(arrays[k], dtype=float).reshape(n, -1) for k in ("q", "v", "a", "tau"))
    contacts = tuple(meta.get("contact_names", ()))
    forces = np.asarray(arrays["forces"], dtype=float).reshape(n, len(contacts), 3)
    in_contact = np.asarray(arrays["in_contact"]).reshape(n, len(contacts)).astype(bool)
    result = Result(
        task=name, robot=str(meta.get("robot") or "unknown"), representation="unknown", status=0, message="trajectory file",
        converged=True, iterations=0, obj_evals=0, grad_evals=0, con_evals=0, jac_evals=0, cost=float("nan"),
        constraint_violation=float("nan"), wall_time_s=0.0, callback_time_s=0.0, n_nodes=n, n_variables=0,
        n_constraints=0, jac_nnz=0, times=times, q=q, v=v, a=a, tau=tau, contact_names=contacts, forces=forces,
        positions=np.zeros_like(forces), in_contact=in_contact, decision=np.zeros(0),
        friction_coefficient=meta.get("friction_coefficient"), force_limit=meta.get("force_limit"),
        dynamics=meta.get("dynamics"), integration=meta.get("integration"),
        start_q=None if meta.get("start_q") is None else np.asarray(meta["start_q"], dtype=float),
        target_q=None if meta.get("target_q") is None else np.asarray(meta["target_q"], dtype=float),
        contact_frames=meta.get("contact_frames"), robot_urdf=meta.get("robot_urdf"), robot_spec=meta.get("robot_spec"),
        terrain=meta.get("terrain"), joint_limits=meta.get("joint_limits") or {},
    )
    _check_shapes(Path(name), result)
    return result


def load_trajectory(path: str | os.PathLike) -> Result:
    """A trajectory to verify: a lietraj result (.npz), or the CSV or JSON layout of docs/verification.md.

    Raises FileNotFoundError or ValueError (naming the file and the problem).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no trajectory file at {path}")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return load_result(path)
    try:
        if suffix == ".json":
            record = json.loads(path.read_text())
            if not isinstance(record, dict):
                raise ValueError("not a JSON object")
            missing = [k for k in ("times", "q", "v", "a", "tau", "contact_names", "forces", "in_contact") if k not in record]
            if missing:
                raise ValueError(f"missing {', '.join(missing)}")
            _check_json_shapes(record)
            return trajectory_result(record, robot_paths(record, path.parent, installed_path), str(path))
        if suffix == ".csv":
            return _read_csv(path)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is not a readable trajectory: {error}") from None
    raise ValueError(f"{path}: unknown trajectory format {suffix!r} (.npz, .csv or .json)")


def _check_json_shapes(record: dict[str, Any]) -> None:
    """Raise ValueError naming the first array of a trajectory JSON that is not numbers of the layout's shape:
    times (N+1), q, v, a, tau (N+1 rows each, of equal length), forces (N+1 x P x 3), in_contact (N+1 x P)."""
    if not isinstance(record["times"], list) or not isinstance(record["contact_names"], list):
        raise ValueError("times and contact_names must be lists")
    n, points = len(record["times"]), len(record["contact_names"])
    shapes = {"times": (n,), "q": (n, None), "v": (n, None), "a": (n, None), "tau": (n, None), "forces": (n, points, 3),
              "in_contact": (n, points)}
    for name, shape in shapes.items():
        expected = " x ".join("*" if size is None else str(size) for size in shape)
        try:
            array = np.asarray(record[name], dtype=float)
        except (ValueError, TypeError):
            raise ValueError(f"{name} must be numbers, {expected} (in rows of equal length)") from None
        if array.ndim != len(shape) or any(size is not None and size != actual for size, actual in zip(shape, array.shape)):
            raise ValueError(f"{name} is {' x '.join(map(str, array.shape))}, not {expected} (N+1 = {n} times, P = {points} contact_names)")


def _read_csv(path: Path) -> Result:
    meta: dict[str, Any] = {}
    lines = path.read_text().splitlines()
    first = 0
    while first < len(lines) and lines[first].startswith("#"):
        key, _, value = lines[first][1:].partition("=")
        try:
            meta[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(f"line {first + 1} is not a '# key = JSON value' metadata line: {lines[first]!r}") from None
        first += 1
    if first == len(lines):
        raise ValueError("no header row of column names")
    header = [name.strip() for name in lines[first].split(",")]
    check_csv_columns(header)
    rows = [(number, line) for number, line in enumerate(lines[first + 1 :], start=first + 2) if line.strip()]
    table = np.empty((len(rows), len(header)))
    for i, (number, line) in enumerate(rows):
        values = line.split(",")
        if len(values) != len(header):
            raise ValueError(f"line {number} has {len(values)} values, but the header names {len(header)} columns")
        try:
            table[i] = [float(value) for value in values]
        except ValueError:
            bad = next(j for j, value in enumerate(values) if not _is_float(value))
            raise ValueError(f"line {number}, column {header[bad]}: {values[bad].strip()!r} is not a number") from None
    column = {name: i for i, name in enumerate(header)}
    contacts = [name[: -len("_active")] for name in header if name.endswith("_active")]
    pick = lambda prefix: [i for name, i in column.items() if name.startswith(prefix)]
    base = [column[f"base_{c}"] for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    arrays = {
        "times": table[:, column["time"]],
        "q": table[:, base + pick("q_")],
        "v": table[:, pick("v_")],
        "a": table[:, pick("a_")],
        "tau": table[:, pick("tau_")],
        "forces": table[:, [column[f"{c}_f{axis}"] for c in contacts for axis in "xyz"]],
        "in_contact": table[:, [column[f"{c}_active"] for c in contacts]] > 0.5,
    }
    meta["contact_names"] = contacts
    return trajectory_result(arrays, robot_paths(meta, path.parent, installed_path), str(path))


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_csv_columns(header: list[str]) -> None:
    """Raise ValueError naming the columns a trajectory CSV's header lacks, repeats or does not know, judged
    from the columns it has (:func:`csv_header`'s layout): each joint velocity ``v_<dof>`` comes with
    ``a_<dof>``, ``tau_<dof>`` and a coordinate ``q_<dof>`` (or ``q_<dof>_0``: a joint with more
    coordinates than velocities), each coordinate with a velocity, each contact with its three force
    components and its ``_active`` flag."""
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise ValueError(f"repeated column(s) {', '.join(repeated)}")
    fixed = ["time", *(f"base_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")), *(f"{r}_base_{c}" for r in "va" for c in _TWIST)]
    rates = ("v_", "a_", "tau_")

    def dofs(*prefixes: str) -> list[str]:
        return list(dict.fromkeys(name[len(p):] for p in prefixes for name in header if name.startswith(p) and name not in fixed))

    def stem(coordinate: str) -> str:  # "j_2" -> "j"
        head, _, index = coordinate.rpartition("_")
        return head if index.isdigit() else coordinate

    velocities, coordinates = dofs(*rates), dofs("q_")
    joint_columns = set(fixed) | {f"q_{c}" for c in coordinates} | {f"{r}{d}" for r in rates for d in velocities}
    contacts = dict.fromkeys(name.rpartition("_")[0] for name in header
                             if name not in joint_columns and name.rpartition("_")[2] in ("fx", "fy", "fz", "active"))
    needed = fixed + [f"{r}{d}" for d in velocities for r in rates]
    needed += [f"q_{d}" for d in velocities if f"q_{d}" not in header and f"q_{d}_0" not in header]
    needed += [f"{r}{c}" for c in coordinates if not {c, stem(c), f"{stem(c)}_0"} & set(velocities) for r in rates]
    needed += [f"{c}_{end}" for c in contacts for end in ("fx", "fy", "fz", "active")]
    missing = [name for name in dict.fromkeys(needed) if name not in header]
    if missing:
        raise ValueError(f"missing column(s) {', '.join(missing)}")
    unknown = [name for name in header if name not in set(needed) | joint_columns]
    if unknown:
        raise ValueError(f"unknown column(s) {', '.join(unknown)} (the layout: docs/verification.md)")
