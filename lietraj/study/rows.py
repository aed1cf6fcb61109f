"""What every report reads of the store's rows: whether a run finished, and the order of tasks and representations."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any


def in_order(values: Iterable, preferred: Sequence) -> list:
    """The distinct ``values``, those in ``preferred`` first in its order, the others after them sorted."""
    return sorted(set(values), key=lambda v: (preferred.index(v) if v in preferred else len(preferred), v))


def ran_ok(row: dict[str, Any]) -> bool:
    """The run finished (no error, no timeout): its solver statistics are there, converged or not."""
    return row.get("run_status") == "ok"
