"""Result files: one ``.npz`` of arrays plus JSON metadata.

The ``.npz`` holds each array field of :class:`~lietraj.result.Result` under
its own name and a ``metadata`` entry: a JSON string with every other field,
the file format and version, the versions of lietraj, Pinocchio and Ipopt, and
the date. Files are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import os
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._version import __version__
from ..result import Result
from ..urdf import installed_path, portable_path

FORMAT = "lietraj-result"
FORMAT_VERSION = 1
ARRAY_FIELDS = ("times", "q", "v", "a", "tau", "forces", "positions", "in_contact", "decision")
#: Arrays stored when the result has them (older files lack them).
OPTIONAL_ARRAY_FIELDS = ("start_q", "target_q")
SCALAR_FIELDS = tuple(f.name for f in dataclasses.fields(Result) if f.name not in ARRAY_FIELDS + OPTIONAL_ARRAY_FIELDS)
_REQUIRED = tuple(
    f.name
    for f in dataclasses.fields(Result)
    if f.name not in ARRAY_FIELDS
    and f.default is dataclasses.MISSING
    and f.default_factory is dataclasses.MISSING
)


def versions() -> dict[str, str]:
    """Versions of lietraj (:data:`lietraj.__version__`), Pinocchio and Ipopt ("unknown" where Ipopt's cannot be found)."""
    try:
        import cyipopt

        ipopt = getattr(cyipopt, "IPOPT_VERSION", None)
        ipopt_version = ".".join(map(str, ipopt)) if isinstance(ipopt, tuple) else str(ipopt or "unknown")
    except ImportError:
        ipopt_version = "unknown"
    return {"lietraj": __version__, "pinocchio": pin.__version__, "ipopt": ipopt_version}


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
    meta = robot_paths({name: getattr(result, name) for name in SCALAR_FIELDS}, path.parent, portable_path)
    meta["contact_names"] = list(result.contact_names)
    meta |= {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "versions": versions(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    text = json.dumps(meta, default=_json_default)
    arrays = {name: np.asarray(getattr(result, name)) for name in ARRAY_FIELDS}
    arrays |= {name: np.asarray(getattr(result, name)) for name in OPTIONAL_ARRAY_FIELDS if getattr(result, name) is not None}
    with atomic_write(path) as file:
        np.savez_compressed(file, metadata=np.array(text), **arrays)
    return path


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb"):
    """Open a temporary file next to ``path`` and move it onto ``path`` only once it is written whole.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` is left as it was: a file is written whole or not at all.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, mode) as file:
            yield file
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def robot_paths(meta: dict[str, Any], folder: Path, convert: Callable[[str, Path], Any]) -> dict[str, Any]:
    """``meta`` with the paths that rebuild its robot (``robot_urdf``, and ``robot_spec``'s ``urdf_path`` and
    ``package_dir``) passed through ``convert(path, folder)``: :func:`~lietraj.urdf.portable_path` when a file
    in ``folder`` is written, so that it names no path of this install, :func:`~lietraj.urdf.installed_path` when
    it is read."""
    meta = dict(meta)
    if meta.get("robot_urdf"):
        meta["robot_urdf"] = str(convert(meta["robot_urdf"], folder))
    spec = meta.get("robot_spec")
    if spec:
        meta["robot_spec"] = {**spec, **{key: str(convert(spec[key], folder)) for key in ("urdf_path", "package_dir") if spec.get(key)}}
    return meta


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
            meta = robot_paths(meta, path.parent, installed_path)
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
            if arrays:
                loaded |= {name: npz[name] for name in OPTIONAL_ARRAY_FIELDS if name in npz.files}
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
