"""Many solves in parallel, each stored as it finishes: worker processes or a Dask cluster.

:func:`sweep` skips the runs already in the store (resume), runs the rest on a
``ProcessPoolExecutor`` (or ``distributed.Client(...).get_executor()``), and
records every run, including those that raise, kill their worker or exceed the
time limit, so the sweep always goes on.

One file past 300 lines, on purpose: the runner, the two time guards, the
failure records and the loop that survives a broken pool are one protocol
(what a worker returns is what the loop stores), read best in one place.
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from .store import Store, code_version, options_hash

#: Ipopt's "maximum CPU time exceeded" (-4) and "maximum wall time exceeded" (-5).
TIMEOUT_STATUSES = {-4, -5}
Runner = Callable[[str, str, float, int, dict], dict]


@dataclass(frozen=True)
class RunSpec:
    """One run of the study."""

    task: str
    representation: str
    sigma: float = 0.0
    seed: int = 0

    def key(self) -> tuple[str, str, float, int]:
        return (self.task, self.representation, float(self.sigma), int(self.seed))

    def fields(self) -> dict[str, Any]:
        return dict(task=self.task, representation=self.representation, sigma=float(self.sigma), seed=int(self.seed))


def grid(tasks: Iterable[str], representations: Iterable[str], sigmas: Iterable[float] = (0.0,), seeds: int = 1) -> list[RunSpec]:
    """Every (task, representation, sigma, seed) combination, seeds 0..seeds-1, seed by seed.

    Seed-major order: a sweep stopped part-way has covered every task,
    representation and sigma with the same number of replicates.
    """
    tasks, representations, sigmas = list(tasks), list(representations), list(sigmas)
    return [RunSpec(t, r, float(s), n) for n in range(seeds) for s in sigmas for t in tasks for r in representations]


def solve_summary(task: str, representation: str, sigma: float, seed: int, options: dict, keep: Path | None = None) -> dict:
    """The real runner: :func:`lietraj.run.run_task` then :func:`lietraj.run.summary`; with ``keep``, the
    result file goes there too (:func:`result_file`), so that it can be checked again later. With
    ``options["simulate"]`` (hashed with the options, so such runs are rows of their own), the plan is run in
    MuJoCo too and the summary gets its figures as ``"simulation"`` (:func:`lietraj.sim.simulation_summary`)."""
    from ..io import save_result
    from ..nlp import STUDY_OPTIONS
    from ..run import run_task, summary

    options = dict(options)
    simulate = options.pop("simulate", False)
    result = run_task(task, representation, sigma=sigma, seed=seed, defaults=STUDY_OPTIONS, stop="converged", **options)  # the paper's settings
    if keep is not None:
        path = result_file(keep, task, representation, sigma, seed, options)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_result(result, path)
    record = summary(result)
    if simulate and not result.interrupted:
        from ..sim import simulation_summary

        record["simulation"] = simulation_summary(result)[1]
    return record


def result_file(folder: Path, task: str, representation: str, sigma: float, seed: int, options: dict) -> Path:
    """Where a kept run's result goes: one name per run and formulation."""
    formulation = "-".join(str(options[k]) for k in ("force_bound", "stock_limits", "dynamics", "free_durations") if k in options)
    return Path(folder) / f"{task}-{representation}-{sigma:g}-{seed}{'-' + formulation if formulation else ''}.npz"


class RunTimeout(BaseException):
    """Raised inside a run that exceeds the hard time limit (a BaseException so no ``except Exception`` eats it)."""


@contextmanager
def hard_limit(seconds: float):
    """Raise :class:`RunTimeout` in the calling thread after ``seconds`` (at its next Python instruction).

    In a main thread (a process-pool worker) this is SIGALRM; elsewhere (a Dask
    worker thread) an asynchronous exception from a timer thread.
    """
    if threading.current_thread() is threading.main_thread():
        def expire(signum, frame):
            raise RunTimeout

        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
        return
    lock, active, ident = threading.Lock(), [True], threading.get_ident()

    def inject():
        with lock:
            if active[0]:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(ident), ctypes.py_object(RunTimeout))

    timer = threading.Timer(seconds, inject)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            active[0] = False
        timer.cancel()


def hard_timeout(timeout_s: float) -> float:
    """The hard guard's limit: Ipopt's ``max_wall_time`` plus a grace period for setup and verification."""
    return timeout_s + max(5.0, 0.1 * timeout_s)


def execute(runner: Runner, spec: RunSpec, options: dict, timeout_s: float) -> dict:
    """Run one spec in a worker; never raises for a failed run: the record carries ``run_status`` and ``error``."""
    started = time.perf_counter()
    record: dict[str, Any] = {}
    try:
        with hard_limit(hard_timeout(timeout_s)):
            record = dict(runner(spec.task, spec.representation, spec.sigma, spec.seed, {**options, "max_wall_time": float(timeout_s)}))
        if record.get("status") in TIMEOUT_STATUSES:
            run_status, error = "timeout", f"Ipopt stopped at max_wall_time = {timeout_s:g} s"
        else:
            run_status, error = "ok", None
    except RunTimeout:
        run_status, error = "timeout", f"stopped by the hard time limit of {hard_timeout(timeout_s):g} s"
    except Exception:
        run_status, error = "error", traceback.format_exc()
    return {**formulation(options), **record, **spec.fields(), "run_status": run_status, "error": error,
            "elapsed_s": time.perf_counter() - started, "host": socket.gethostname()}


def formulation(options: dict) -> dict:
    """The formulation options of a run (:data:`lietraj.run.FORMULATION_DEFAULTS`, overridden by ``options``)."""
    from ..run import FORMULATION_DEFAULTS

    return {key: options.get(key, default) for key, default in FORMULATION_DEFAULTS.items()}


def failure(spec: RunSpec, status: str, error: str, options: dict | None = None) -> dict:
    """The record of a run that produced no summary."""
    return {**formulation(options or {}), **spec.fields(), "run_status": status, "error": error, "host": None, "elapsed_s": None}


@dataclass
class SweepStats:
    """What a sweep did: runs asked for, already stored, finished now, failed now, stopped by Ctrl-C."""

    total: int
    skipped: int
    finished: int = 0
    failed: int = 0
    interrupted: bool = False


class Progress:
    """One status line on a stream: done/total, failures, running, elapsed, ETA; in place on a terminal."""

    def __init__(self, total: int, skipped: int, stream: TextIO | None):
        self.total, self.skipped, self.stream = total, skipped, stream
        self.finished = self.failed = self.running = 0
        self.started = time.monotonic()
        self.tty = bool(stream is not None and hasattr(stream, "isatty") and stream.isatty())
        self.shown = ""

    def update(self, failed: bool) -> None:
        self.finished += 1
        self.failed += failed
        self.show(new_line=not self.tty)

    def line(self) -> str:
        elapsed = time.monotonic() - self.started
        remaining = self.total - self.skipped - self.finished
        eta = _duration(elapsed / self.finished * remaining) if self.finished else "--"
        stored = f" ({self.skipped} stored earlier)" if self.skipped else ""
        return (f"study: {self.skipped + self.finished}/{self.total} done{stored}, {self.failed} failed, "
                f"{self.running} running, elapsed {_duration(elapsed)}, ETA {eta}")

    def show(self, new_line: bool = False) -> None:
        if self.stream is None:
            return
        line = self.line()
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K")
        elif new_line:
            self.stream.write(line + "\n")
        self.stream.flush()
        self.shown = line

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


def _ignore_sigint() -> None:
    """Pool worker initializer: Ctrl-C is the main process's business (a solve in progress stops itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def open_executor(workers: int | None = None, scheduler: str | None = None) -> tuple[Executor, Callable[[], None] | None]:
    """A process pool of ``workers`` (default: one per core), or the executor of the Dask cluster at ``scheduler``.

    Returns the executor and, for Dask, a function that closes the client.
    """
    if scheduler is None:
        return ProcessPoolExecutor(max_workers=workers or os.cpu_count(), initializer=_ignore_sigint), None
    try:
        from distributed import Client
    except ImportError:
        raise RuntimeError(
            "--scheduler needs Dask's distributed scheduler, which is an optional extra: "
            "pip install 'lietraj[dask]'  (or: pip install 'dask[distributed]')"
        ) from None
    try:
        client = Client(scheduler)
    except OSError as error:
        raise RuntimeError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
    return client.get_executor(pure=False), client.close


def sweep(
    specs: Sequence[RunSpec],
    database: str | Path,
    *,
    options: dict[str, Any] | None = None,
    timeout_s: float = 1800.0,
    workers: int | None = None,
    scheduler: str | None = None,
    runner: Runner = solve_summary,
    retry_failed: bool = False,
    progress: TextIO | None = sys.stderr,
) -> SweepStats:
    """Run every spec not yet in the store at ``database`` and store each as it finishes.

    ``options`` are Ipopt options on top of the study's; with ``timeout_s`` they
    go to every run (as ``max_wall_time``, plus a hard guard). ``runner`` must be
    a module-level function ``(task, representation, sigma, seed, options) ->
    summary dict`` (picklable). Failed runs are stored too; ``retry_failed``
    runs them again. Ctrl-C stops the sweep; finished runs stay stored.
    """
    options = dict(options or {})
    unique = list(dict.fromkeys(specs))
    with Store(database) as store:
        stored = store.finished(options_hash(options), include_failed=not retry_failed)
        pending = deque(s for s in unique if s.key() not in stored)
        stats = SweepStats(total=len(unique), skipped=len(unique) - len(pending))
        bar = Progress(stats.total, stats.skipped, progress)
        if not pending:
            bar.show(new_line=True)
            bar.close()
            return stats
        runs = Runs(store, pending, stats, bar, options, timeout_s, runner, workers, scheduler)
        try:
            runs.run()
        except KeyboardInterrupt:
            stats.interrupted = True
        finally:
            bar.running = 0
            bar.close()
            runs.close()
    return stats


class Runs:
    """A sweep's runs on its executor: submitted up to the pool's size, stored as each finishes, and after a
    pool breaks, the runs that were in flight run again one at a time (so that a second break is theirs)."""

    def __init__(self, store: Store, pending: deque[RunSpec], stats: SweepStats, bar: Progress, options: dict[str, Any],
                 timeout_s: float, runner: Runner, workers: int | None, scheduler: str | None):
        self.store, self.pending, self.stats, self.bar = store, pending, stats, bar
        self.options, self.timeout_s, self.runner, self.workers = options, timeout_s, runner, workers
        self.key_hash, self.version = options_hash(options), code_version()
        self.executor, self.close_client = open_executor(workers, scheduler)
        self.pooled = self.close_client is None
        self.limit = (workers or os.cpu_count() or 1) if self.pooled else len(pending)
        self.inflight: dict[Future, RunSpec] = {}
        self.suspects: set[RunSpec] = set()  # in flight when a pool broke: rerun alone, so a second break is theirs

    def run(self) -> None:
        """Until every run is stored: submit, collect, and start a new pool when one breaks."""
        while self.pending or self.inflight:
            if not (self.submit() and self.collect()):
                self.renew_pool()
            self.bar.running = len(self.inflight)
            self.bar.show()

    def submit(self) -> bool:
        """Fill the executor up to its limit (a suspect runs alone); False if the pool broke."""
        while self.pending and len(self.inflight) < self.limit and not self.suspects.intersection(self.inflight.values()):
            if self.pending[0] in self.suspects and self.inflight:
                break
            try:
                self.inflight[self.executor.submit(execute, self.runner, self.pending[0], self.options, self.timeout_s)] = self.pending[0]
            except BrokenProcessPool:
                return False
            self.pending.popleft()
        return True

    def collect(self) -> bool:
        """Store the runs that finish within a second; False if the pool broke."""
        self.bar.running = len(self.inflight)
        done, _ = wait(list(self.inflight), timeout=1.0, return_when=FIRST_COMPLETED)
        broken = False
        for future in done:
            broken |= not self.handle(future, self.inflight.pop(future))
        return not broken

    def renew_pool(self) -> None:
        """Every run in flight died with the pool: collect them, then start a new pool."""
        rest, _ = wait(list(self.inflight))
        for future in rest:
            self.handle(future, self.inflight.pop(future))
        self.executor.shutdown(wait=True)
        self.executor, _ = open_executor(self.workers, None)

    def handle(self, future: Future, spec: RunSpec) -> bool:
        """Store a finished future's record; False if its pool broke and it was put back in the queue."""
        try:
            record = future.result()
        except BrokenProcessPool:
            if spec not in self.suspects:
                self.suspects.add(spec)
                self.pending.appendleft(spec)
                return False
            record = failure(spec, "error", "the worker process died while running this run alone "
                                            "(killed, out of memory, or a crash in native code)", self.options)
        except Exception:  # e.g. Dask's KilledWorker, or a runner that cannot be pickled
            record = failure(spec, "error", traceback.format_exc(), self.options)
        if record.get("interrupted"):  # a Ctrl-C reached the solve: not a finished run
            return True
        self.store.put({**record, "options_hash": self.key_hash, "code_version": self.version})
        self.stats.finished += 1
        self.stats.failed += record["run_status"] != "ok"
        self.bar.running = len(self.inflight)
        self.bar.update(record["run_status"] != "ok")
        return True

    def close(self) -> None:
        """Shut the executor down: a pool's after cancelling what has not started, a Dask client's at once."""
        if self.pooled:
            self.executor.shutdown(wait=True, cancel_futures=True)
        else:
            self.executor.shutdown(wait=False)
            self.close_client()
