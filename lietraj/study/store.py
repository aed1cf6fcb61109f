"""The study's results store: one SQLite row per finished run (``DIR/study.sqlite``).

A row is keyed by (task, representation, sigma, seed, options_hash). The hash
covers the Ipopt options and the code version, so changing either starts a
fresh set of rows instead of mixing old and new results. Each row is written
in its own transaction; the database is in WAL mode with a busy timeout, so
several processes can write at once and a killed sweep never leaves a
half-written row.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..run import SUMMARY_KEYS

KEY_COLUMNS = ("task", "representation", "sigma", "seed", "options_hash")
#: Scalar columns besides the key: the summary figures, then the sweep's own.
VALUE_COLUMNS = tuple(k for k in SUMMARY_KEYS if k not in KEY_COLUMNS) + (
    "verify_passed", "run_status", "error", "elapsed_s", "host", "code_version", "finished_at",
)
#: Ipopt options that do not change a run's outcome when it finishes within them (not hashed).
UNHASHED_OPTIONS = ("max_wall_time", "print_level")
#: Parts of the package that take no part in a solve; editing them keeps old rows valid. ``problems``:
#: the task files' folder, a subpackage only once installed (its ``__init__.py`` would make a pip
#: install's hash differ from a checkout's); the study's task files are hashed by name instead.
_NOT_SOLVER = ("study", "viz", "cli.py", "solve_cli.py", "verdicts.py", "problems")


def hashed_files(package: Path = Path(__file__).resolve().parent.parent) -> list[Path]:
    """The files :func:`code_version` hashes: the solver's source files in ``package`` (lietraj's folder)
    and the study's task files (the examples beside them in ``problems/``, e.g. on terrain, are not part
    of the study)."""
    from ..tasks import STUDY_TASKS, problems_directory

    files = [p for p in sorted(package.rglob("*.py")) if p.relative_to(package).parts[0] not in _NOT_SOLVER]
    return files + [problems_directory() / f"{task}.toml" for task in STUDY_TASKS]


@lru_cache(maxsize=1)
def code_version() -> str:
    """lietraj's version plus a hash of :func:`hashed_files`: the same in a checkout and a pip install."""
    from .._version import __version__ as version

    digest = hashlib.sha256()
    for path in hashed_files():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return f"{version}+{digest.hexdigest()[:12]}"


def options_hash(options: dict[str, Any], version: str | None = None) -> str:
    """A short hash of the Ipopt options (study defaults plus overrides) and the code version."""
    from ..nlp import STUDY_OPTIONS

    effective = {k: v for k, v in {**STUDY_OPTIONS, **options}.items() if k not in UNHASHED_OPTIONS}
    text = json.dumps({"ipopt": effective, "code": version or code_version()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class Store:
    """The SQLite database of finished runs; use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path, timeout_s: float = 60.0):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.connection = sqlite3.connect(self.path, timeout=timeout_s)
        self.connection.execute(f"PRAGMA busy_timeout = {int(timeout_s * 1000)}")
        self.connection.execute("PRAGMA journal_mode = WAL")
        columns = ", ".join(
            ["task TEXT NOT NULL", "representation TEXT NOT NULL", "sigma REAL NOT NULL", "seed INTEGER NOT NULL",
             "options_hash TEXT NOT NULL"] + list(VALUE_COLUMNS) + ["record TEXT NOT NULL"]
        )
        with self.connection:
            self.connection.execute(f"CREATE TABLE IF NOT EXISTS runs ({columns}, PRIMARY KEY ({', '.join(KEY_COLUMNS)}))")
            present = {row[1] for row in self.connection.execute("PRAGMA table_info(runs)")}
            for column in VALUE_COLUMNS:  # a store written by an older lietraj lacks the newer summary figures
                if column not in present:
                    self.connection.execute(f"ALTER TABLE runs ADD COLUMN {column}")

    def put(self, record: dict[str, Any]) -> None:
        """Insert (or replace) one run in its own transaction; ``record`` holds the key fields and the summary."""
        row = {k: record.get(k) for k in KEY_COLUMNS + VALUE_COLUMNS}
        missing = [k for k in KEY_COLUMNS if row[k] is None]
        if missing:
            raise ValueError(f"record lacks key fields {missing}")
        row["verify_passed"] = (record.get("verify") or {}).get("passed")
        row["finished_at"] = row["finished_at"] or time.strftime("%Y-%m-%dT%H:%M:%S")
        row["record"] = json.dumps(record, default=_jsonable)
        names = list(row)
        with self.connection:
            self.connection.execute(
                f"INSERT OR REPLACE INTO runs ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})",
                [_sql_value(row[n]) for n in names],
            )

    def finished(self, options_hash: str, include_failed: bool = True) -> set[tuple[str, str, float, int]]:
        """Keys (task, representation, sigma, seed) already stored under ``options_hash``."""
        query = "SELECT task, representation, sigma, seed FROM runs WHERE options_hash = ?"
        if not include_failed:
            query += " AND run_status = 'ok'"
        return {tuple(r) for r in self.connection.execute(query, (options_hash,))}

    def rows(self, latest: bool = True) -> list[dict[str, Any]]:
        """Every stored run as its full record (plus the scalar columns); with ``latest``, only the most
        recently finished row of each (task, representation, sigma, seed)."""
        cursor = self.connection.execute("SELECT * FROM runs ORDER BY finished_at, rowid")
        names = [d[0] for d in cursor.description]
        out: dict[tuple, dict[str, Any]] = {}
        for i, values in enumerate(cursor):
            row = dict(zip(names, values))
            full = json.loads(row.pop("record"))
            record = {**row, **full}
            out[(row["task"], row["representation"], row["sigma"], row["seed"]) if latest else i] = record
        return list(out.values())

    def count(self) -> int:
        return self.connection.execute("SELECT COUNT(*) FROM runs").fetchone()[0]

    def close(self) -> None:
        self.connection.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _sql_value(value: Any) -> Any:
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, default=_jsonable)
    if hasattr(value, "item"):  # numpy scalar
        return value.item()
    return value


def _jsonable(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else str(value)
