"""The checks of a task file's values (:class:`TaskFile`): each error is one line that names the file and the key,
shared by the readers of lietraj.tasks."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn


@dataclass(frozen=True)
class TaskFile:
    """The checks of one task file's values: each error is one line that names the file and the key."""

    path: Path

    def fail(self, message: str) -> NoReturn:
        raise ValueError(f"{self.path}: {message}")

    def check_keys(self, table: dict, allowed: set[str], required: Iterable[str], where: str = "") -> None:
        """Fail on a key of ``table`` not in ``allowed`` or a ``required`` one missing (``where``: the table's prefix)."""
        for key in table:
            if key not in allowed:
                self.fail(f"{where}unknown key {key!r} (allowed: {', '.join(sorted(allowed))})")
        for key in required:
            if key not in table:
                self.fail(f"{where}missing key {key!r}")

    def number(self, value: Any, key: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"{key} must be a number, got {value!r}")
        if positive and not value > 0:
            self.fail(f"{key} must be positive, got {value}")
        return float(value)

    def pair(self, value: Any, key: str, positive: bool = False) -> tuple[float, float]:
        """A [lower, upper] list of two numbers."""
        if not isinstance(value, list) or len(value) != 2:
            self.fail(f"{key} must be a number or a list [lower, upper], got {value!r}")
        return self.number(value[0], key, positive), self.number(value[1], key, positive)

    def vector(self, value: Any, key: str) -> tuple[float, float, float]:
        if not isinstance(value, list) or len(value) != 3:
            self.fail(f"{key} must be a list of 3 numbers, got {value!r}")
        return tuple(self.number(v, key) for v in value)

    def made(self, make: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``make(*args, **kwargs)``, its ValueError (an option object's check) named with the file."""
        try:
            return make(*args, **kwargs)
        except ValueError as error:
            self.fail(str(error))
