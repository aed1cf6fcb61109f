"""Result files: one ``.npz`` of arrays plus JSON metadata, and CSV export.

The ``.npz`` holds each array field of :class:`~lietraj.result.Result` under
its own name and a ``metadata`` entry: a JSON string with every other field,
the file format and version, the versions of lietraj, Pinocchio and Ipopt, and
the date. Files are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .result import Result

FORMAT = "lietraj-result"
FORMAT_VERSION = 1
ARRAY_FIELDS = ("times", "q", "v", "a", "tau", "forces", "positions", "in_contact", "decision")
SCALAR_FIELDS = tuple(f.name for f in dataclasses.fields(Result) if f.name not in ARRAY_FIELDS)
_REQUIRED = tuple(
    f.name
    for f in dataclasses.fields(Result)
    if f.name not in ARRAY_FIELDS
    and f.default is dataclasses.MISSING
    and f.default_factory is dataclasses.MISSING
)


def versions() -> dict[str, str]:
    """Versions of lietraj, Pinocchio and Ipopt ("unknown" where they cannot be found)."""
    try:
        lietraj_version = importlib.metadata.version("lietraj")
    except importlib.metadata.PackageNotFoundError:
        lietraj_version = "unknown"
    try:
        import cyipopt

        ipopt = getattr(cyipopt, "IPOPT_VERSION", None)
        ipopt_version = ".".join(map(str, ipopt)) if isinstance(ipopt, tuple) else str(ipopt or "unknown")
    except ImportError:
        ipopt_version = "unknown"
    return {"lietraj": lietraj_version, "pinocchio": pin.__version__, "ipopt": ipopt_version}


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} {value!r} in result metadata")


def save_result(result: Result, path: str | os.PathLike) -> Path:
    """Write ``result`` to one ``.npz`` file at exactly ``path`` (no suffix added).

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    meta = {name: getattr(result, name) for name in SCALAR_FIELDS}
    meta["contact_names"] = list(result.contact_names)
    meta |= {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "versions": versions(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    text = json.dumps(meta, default=_json_default)
    arrays = {name: np.asarray(getattr(result, name)) for name in ARRAY_FIELDS}
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as file:
        np.savez_compressed(file, metadata=np.array(text), **arrays)
    os.replace(tmp, path)
    return path


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON metadata of a result file (scalar fields, versions, date)."""
    return _read(Path(path), arrays=False)[0]


def load_result(path: str | os.PathLike) -> Result:
    """Read a file written by :func:`save_result`.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file is not a readable lietraj result (not an .npz, truncated,
        corrupted, another program's .npz, inconsistent shapes); the message
        names the file and the problem.
    """
    path = Path(path)
    meta, arrays = _read(path, arrays=True)
    fields = {name: meta[name] for name in SCALAR_FIELDS if name in meta}
    fields["contact_names"] = tuple(fields["contact_names"])
    result = Result(**fields, **arrays)
    _check_shapes(path, result)
    return result


def _read(path: Path, arrays: bool) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if not path.is_file():
        raise FileNotFoundError(f"no result file at {path}")
    with open(path, "rb") as file:
        head = file.read(4)
    if head != b"PK\x03\x04":
        raise ValueError(f"{path} is not a lietraj result: not an .npz (zip) file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            if "metadata" not in npz.files:
                raise ValueError(f"{path} is an .npz file but not a lietraj result: it has no 'metadata' entry")
            meta = json.loads(str(npz["metadata"]))
            if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                raise ValueError(f"{path} is an .npz file but not a lietraj result: its metadata is not {FORMAT!r}")
            if meta.get("format_version", 0) > FORMAT_VERSION:
                raise ValueError(
                    f"{path} has result format version {meta['format_version']}; "
                    f"this lietraj reads up to {FORMAT_VERSION}, upgrade lietraj"
                )
            missing = [n for n in _REQUIRED if n not in meta]
            missing += [n for n in ARRAY_FIELDS if arrays and n not in npz.files]
            if missing:
                raise ValueError(f"{path} is an incomplete lietraj result: missing {', '.join(missing)}")
            loaded = {name: npz[name] for name in ARRAY_FIELDS} if arrays else {}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, json.JSONDecodeError) as error:
        raise ValueError(f"{path} is a truncated or corrupted result file: {error}") from error
    except ValueError as error:
        if str(path) in str(error):
            raise
        raise ValueError(f"{path} is a truncated or corrupted result file: {error}") from error
    return meta, loaded


def _check_shapes(path: Path, r: Result) -> None:
    n, p = len(r.times), len(r.contact_names)
    expected = {
        "q": (n, None),
        "v": (n, None),
        "a": (n, r.v.shape[-1] if r.v.ndim == 2 else None),
        "tau": (n, r.v.shape[-1] - 6 if r.v.ndim == 2 else None),
        "forces": (n, p, 3),
        "positions": (n, p, 3),
        "in_contact": (n, p),
    }
    for name, shape in expected.items():
        actual = getattr(r, name).shape
        if len(actual) != len(shape) or any(e is not None and e != a for e, a in zip(shape, actual)):
            shown = tuple("*" if e is None else e for e in shape)
            raise ValueError(f"{path} is an inconsistent lietraj result: {name} has shape {actual}, expected {shown}")


def csv_header(result: Result, model: pin.Model) -> list[str]:
    """Column names for :func:`export_csv`."""
    joints = []
    for j in range(2, model.njoints):  # skip universe and the free-flyer root
        nq = model.joints[j].nq
        joints += [model.names[j]] if nq == 1 else [f"{model.names[j]}_{i}" for i in range(nq)]
    columns = ["time"] + [f"base_{c}" for c in ("x", "y", "z", "qx", "qy", "qz", "qw")]
    columns += [f"q_{j}" for j in joints]
    vjoints = []
    for j in range(2, model.njoints):
        nv = model.joints[j].nv
        vjoints += [model.names[j]] if nv == 1 else [f"{model.names[j]}_{i}" for i in range(nv)]
    columns += [f"v_{j}" for j in vjoints] + [f"tau_{j}" for j in vjoints]
    columns += [f"{c}_f{axis}" for c in result.contact_names for axis in "xyz"]
    return columns


def export_csv(result: Result, path: str | os.PathLike, robot=None) -> Path:
    """Write the trajectory as CSV, one row per node, with a header row.

    Columns: ``time`` (s); base pose ``base_x, base_y, base_z`` (m) and
    ``base_qx, base_qy, base_qz, base_qw``; joint positions ``q_<joint>`` (rad
    or m); joint velocities ``v_<joint>``; joint torques ``tau_<joint>`` (N m
    or N); world-frame contact forces ``<contact>_fx, _fy, _fz`` (N). Joint
    names are the model's: ``robot``'s, or the study robot named ``result.robot``.
    """
    from .robots import load_robot

    model = (robot or load_robot(result.robot)).model
    if result.q.shape[1] != model.nq or result.v.shape[1] != model.nv:
        raise ValueError(
            f"result has nq={result.q.shape[1]}, nv={result.v.shape[1]} but robot {result.robot!r} "
            f"has nq={model.nq}, nv={model.nv}"
        )
    n = len(result.times)
    table = np.hstack(
        [result.times[:, None], result.q, result.v[:, 6:], result.tau, result.forces.reshape(n, -1)]
    )
    path = Path(path)
    np.savetxt(path, table, delimiter=",", header=",".join(csv_header(result, model)), comments="", fmt="%.12g")
    return path
