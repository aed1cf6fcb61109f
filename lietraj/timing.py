"""An optional timer for the callbacks' sections, kept out of the maths.

The transcription calls ``lap(callback, section)`` between its passes and
kinds; :data:`NO_TIMER` (the default) does nothing. The profiler
(:mod:`lietraj.profile`) passes a :class:`SectionTimer` and reads ``section_time``.
"""

from __future__ import annotations

import time
from collections import defaultdict


class NoTimer:
    """A timer that records nothing."""

    def start(self) -> None:
        pass

    def lap(self, callback: str, section: str) -> None:
        pass


class SectionTimer(NoTimer):
    """Adds the time since the last ``start`` or ``lap`` to ``section_time[callback, section]`` (s)."""

    def __init__(self) -> None:
        self.section_time: dict[tuple[str, str], float] = defaultdict(float)
        self._last = time.perf_counter()

    def start(self) -> None:
        self._last = time.perf_counter()

    def lap(self, callback: str, section: str) -> None:
        now = time.perf_counter()
        self.section_time[callback, section] += now - self._last
        self._last = now


NO_TIMER = NoTimer()
