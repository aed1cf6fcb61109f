"""The study machinery: results store, sweeps (process pool and Dask), failures, reports, CLI."""

from __future__ import annotations

import csv
import io
import multiprocessing
import os
import shutil
import sqlite3
import threading
import time

import pytest

from lietraj.environment import describe, environment
from lietraj.study import cli, report
from lietraj.study.store import Store, code_version, hashed_files, options_hash
from lietraj.study.sweep import RunSpec, RunTimeout, grid, hard_limit, sweep

REAL_OPTIONS = {"max_iter": 3}  # a few seconds per sideflip run


# ---------------------------------------------------------------- fake runners (module level: picklable)

def fake_runner(task, representation, sigma, seed, options):
    """A cheap stand-in for the solver: converges in 10 + seed iterations."""
    return dict(task=task, robot="fake", representation=representation, status=0, message="ok", converged=True,
                task_done=seed % 2 == 0, interrupted=False, iterations=10 + seed, obj_evals=11, grad_evals=11,
                con_evals=11, jac_evals=11, cost=1.0 + sigma, constraint_violation=0.0, wall_time_s=0.01,
                callback_time_s=0.0, n_nodes=3, n_variables=9, n_constraints=6, jac_nnz=20,
                flip_angle_rad=None, sigma=sigma, seed=seed, verify={"passed": True}, options=dict(options))


def failing_runner(task, representation, sigma, seed, options):
    """Raises for the 'bad' task, dies for the 'die' task, exceeds Ipopt's time limit for 'slow'."""
    if task == "bad":
        raise RuntimeError("solver exploded")
    if task == "die":
        os._exit(3)
    if task == "slow":
        return {**fake_runner(task, representation, sigma, seed, options), "status": -5, "converged": False}
    return fake_runner(task, representation, sigma, seed, options)


def _write_rows(path, start, count, barrier):
    with Store(path) as store:
        barrier.wait()
        for seed in range(start, start + count):
            store.put({**fake_runner("walk", "se3", 0.1, seed, {}), "options_hash": "h", "run_status": "ok"})


def _row(task="walk", representation="se3", sigma=0.0, seed=0, **values):
    return {**fake_runner(task, representation, sigma, seed, {}), "options_hash": "h", "run_status": "ok", **values}


# ---------------------------------------------------------------- store

def test_store_reinsert_is_idempotent(tmp_path):
    with Store(tmp_path / "s.sqlite") as store:
        store.put(_row(cost=1.0))
        store.put(_row(cost=2.0))
        assert store.count() == 1
        (row,) = store.rows()
        assert row["cost"] == 2.0 and row["verify"] == {"passed": True} and row["verify_passed"] == 1
        assert store.finished("h") == {("walk", "se3", 0.0, 0)} and store.finished("other") == set()
        with pytest.raises(ValueError, match="key"):
            store.put({"task": "walk"})
    mode = sqlite3.connect(tmp_path / "s.sqlite").execute("PRAGMA journal_mode").fetchone()[0]
    assert mode == "wal"


def test_store_from_an_older_lietraj_gains_the_new_columns(tmp_path):
    """A store written before a summary figure existed opens, keeps its rows and stores the new figure."""
    path = tmp_path / "old.sqlite"
    with Store(path) as store:
        store.put(_row(seed=0))
    with sqlite3.connect(path) as connection:
        connection.execute("ALTER TABLE runs DROP COLUMN inverted_fraction")
    with Store(path) as store:
        store.put(_row(seed=1, inverted_fraction=0.9))
        rows = {row["seed"]: row for row in store.rows()}
    assert rows[0]["inverted_fraction"] is None and rows[1]["inverted_fraction"] == 0.9


def test_options_hash_covers_options_and_code():
    assert options_hash({}) == options_hash({"tol": 1e-3})  # the study's own setting
    assert options_hash({}) != options_hash({"max_iter": 3})
    assert options_hash({}) == options_hash({"max_wall_time": 5.0})  # a limit a finished run stayed within
    assert options_hash({}, version="0.1.0+aaaa") != options_hash({}, version="0.1.0+bbbb")
    assert code_version().count("+") >= 1


def test_code_version_hashes_the_same_files_installed_or_checked_out(tmp_path):
    """A pip install puts the task files' folder into the package as ``lietraj/problems/`` with an
    ``__init__.py``; the hash skips that folder and reads the study's task files by name, so stored rows
    made from a checkout are found by an installed lietraj (and the reverse)."""
    from lietraj.tasks import STUDY_TASKS

    checkout = tmp_path / "lietraj"
    for name in ("problem.py", "study/store.py", "viz/player.py"):
        (checkout / name).parent.mkdir(parents=True, exist_ok=True)
        (checkout / name).write_text("")
    installed = tmp_path / "installed"
    shutil.copytree(checkout, installed)
    (installed / "problems").mkdir()
    (installed / "problems" / "__init__.py").write_text("")
    names = [[p.name for p in hashed_files(folder)] for folder in (checkout, installed)]
    assert names[0] == names[1] and "problem.py" in names[0] and "store.py" not in names[0]
    assert all(f"{task}.toml" in names[0] for task in STUDY_TASKS)


def test_two_processes_write_at_once(tmp_path):
    path = tmp_path / "s.sqlite"
    Store(path).close()
    context = multiprocessing.get_context("fork")
    barrier = context.Barrier(2)
    writers = [context.Process(target=_write_rows, args=(path, i * 100, 100, barrier)) for i in range(2)]
    for w in writers:
        w.start()
    for w in writers:
        w.join(60)
    assert [w.exitcode for w in writers] == [0, 0]
    with Store(path) as store:
        assert store.count() == 200
        assert store.connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_resume_skips_finished_runs(tmp_path):
    db, specs = tmp_path / "s.sqlite", grid(["walk", "bad"], ["se3", "rpy"])
    first = sweep(specs, db, runner=failing_runner, workers=1, progress=None)
    assert (first.total, first.skipped, first.finished, first.failed) == (4, 0, 4, 2)
    again = sweep(specs, db, runner=failing_runner, workers=1, progress=None)
    assert (again.skipped, again.finished) == (4, 0)
    retry = sweep(specs, db, runner=failing_runner, workers=1, retry_failed=True, progress=None)
    assert (retry.skipped, retry.finished) == (2, 2)
    other = sweep(specs[:1], db, options={"max_iter": 5}, runner=fake_runner, workers=1, progress=None)
    assert other.finished == 1  # other options: other rows
    with Store(db) as store:
        assert store.count() == 5
        assert len(store.rows()) == 4  # the latest row of each (task, representation, sigma, seed)


def test_failures_are_recorded_and_the_sweep_goes_on(tmp_path):
    db = tmp_path / "s.sqlite"
    specs = grid(["walk", "bad", "die", "slow"], ["se3"]) + [RunSpec("walk", "rpy")]
    stats = sweep(specs, db, runner=failing_runner, workers=2, timeout_s=7.0, progress=None)
    assert (stats.finished, stats.failed) == (5, 3)
    with Store(db) as store:
        rows = {(r["task"], r["representation"]): r for r in store.rows()}
    assert rows["walk", "se3"]["run_status"] == rows["walk", "rpy"]["run_status"] == "ok"
    assert rows["walk", "se3"]["options"]["max_wall_time"] == 7.0  # the time limit reaches Ipopt
    assert rows["bad", "se3"]["run_status"] == "error" and "solver exploded" in rows["bad", "se3"]["error"]
    assert rows["die", "se3"]["run_status"] == "error" and "worker process died" in rows["die", "se3"]["error"]
    assert rows["slow", "se3"]["run_status"] == "timeout" and "max_wall_time" in rows["slow", "se3"]["error"]


@pytest.mark.parametrize("in_thread", [False, True])
def test_hard_limit_stops_python_code(in_thread):
    outcome = []

    def busy():
        started = time.perf_counter()
        try:
            with hard_limit(0.2):
                while time.perf_counter() - started < 5:
                    sum(range(1000))
            outcome.append("ran to the end")
        except RunTimeout:
            outcome.append(time.perf_counter() - started)

    if in_thread:
        thread = threading.Thread(target=busy)
        thread.start()
        thread.join()
    else:
        busy()
    assert isinstance(outcome[0], float) and outcome[0] < 2


# ---------------------------------------------------------------- reports

@pytest.fixture
def fixture_db(tmp_path):
    """Two tasks x two representations: sigma 0, and sigmas 1e-3 / 0.1 with 4 seeds; rpy fails at 0.1."""
    path = tmp_path / "study.sqlite"
    with Store(path) as store:
        for task in ("walk", "backflip"):
            for rep in ("rpy", "se3"):
                store.put(_row(task, rep, 0.0, 0, flip_angle_rad=6.3 if task == "backflip" else None))
                for sigma in (1e-3, 0.1):
                    for seed in range(4):
                        failed = rep == "rpy" and sigma == 0.1 and seed > 0
                        store.put(_row(task, rep, sigma, seed, converged=not failed, task_done=not failed and seed < 2,
                                       iterations=200 if failed else 10 + 5 * seed,
                                       verify={"passed": seed != 1, "drift_position_m": 1e-3 * seed}))
        store.put({**RunSpec("walk", "quat1").fields(), "options_hash": "h", "run_status": "error",
                   "error": "Traceback ...\nRuntimeError: boom"})
    return tmp_path


def test_report_renders_from_the_database_alone(fixture_db):
    written = report.render(fixture_db)
    assert {p.name for p in written} == {"table3.md", "table3.csv", "table4.md", "fig3.png"}
    png = (fixture_db / "fig3.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    table4 = (fixture_db / "table4.md").read_text()
    assert "Rate of convergence to a feasible point" in table4 and "Rate of doing the task" in table4
    assert "| walk | rpy | 100% (4/4) | 25% (1/4) |" in table4  # convergence
    assert "| walk | se3 | 50% (2/4) | 50% (2/4) |" in table4  # task done
    assert "| walk | se3 | 18 [14–21] | 18 [14–21] |" in table4  # iterations: median [p25-p75]
    assert "| walk | se3 | 25% (1/4) | 25% (1/4) |" in table4  # task done and verified (seed 1 fails a check)
    assert "| walk | se3 | 1.5 [3.0] | 1.5 [3.0] |" in table4  # drift (mm), median [largest]
    table3 = (fixture_db / "table3.md").read_text()
    assert "| walk | quat1 |" in table3 and "error: RuntimeError: boom" in table3
    with open(fixture_db / "table3.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 5 and rows[0]["jacobian_evals"] == "22" and {"success", "wall_time_s"} <= set(rows[0])


def test_report_gets_an_executed_column_only_from_simulated_rows(fixture_db):
    """An old store renders as before (no "executed"); rows with a simulation get the column, "–" where a row has none."""
    report.render(fixture_db, which=("table3",))
    before = (fixture_db / "table3.md").read_text()
    assert "executed" not in before.lower()
    with open(fixture_db / "table3.csv") as handle:
        assert tuple(next(csv.reader(handle))) == report.TABLE3_COLUMNS
    figures = {"final_position_m": 0.02, "final_rotation_rad": 0.01, "fell": False}
    with Store(fixture_db / "study.sqlite") as store:
        store.put(_row("walk", "se3", 0.0, 0, finished_at="2099-01-01T00:00:00", simulation={"executed": True, **figures}))
        store.put(_row("backflip", "se3", 0.0, 0, finished_at="2099-01-01T00:00:00", flip_angle_rad=6.3,
                       simulation={"executed": False, **figures, "fell": True}))
    report.render(fixture_db, which=("table3",))
    table3 = (fixture_db / "table3.md").read_text()
    assert "| verified | executed | drift (mm) |" in table3
    rows = {line.split(" | ")[0][2:] + " " + line.split(" | ")[1]: line.split(" | ") for line in table3.splitlines()
            if line.startswith("| walk") or line.startswith("| backflip")}
    assert rows["walk se3"][11] == "yes" and rows["backflip se3"][11] == "no" and rows["walk rpy"][11] == "–"
    with open(fixture_db / "table3.csv") as handle:
        records = {(r["task"], r["representation"]): r for r in csv.DictReader(handle)}
    assert records["backflip", "se3"]["executed"] == "False" and records["backflip", "se3"]["sim_fell"] == "True"
    assert records["walk", "se3"]["sim_final_position_m"] == "0.02" and records["walk", "rpy"]["executed"] == ""


def test_study_simulate_runs_the_simulation_per_run(tmp_path, monkeypatch, go2_hop):
    """--simulate reaches each run (hashed: rows of their own), is not an Ipopt option, and its figures go into the row."""
    import importlib

    import lietraj.run
    import lietraj.sim

    sweep_module = importlib.import_module("lietraj.study.sweep")  # the package's name "sweep" is the function

    seen = {}

    def fake_run_task(task, representation, **options):
        seen.update(options)
        return go2_hop

    monkeypatch.setattr(lietraj.run, "run_task", fake_run_task)
    monkeypatch.setattr(lietraj.sim, "simulation_summary", lambda result: (None, {"executed": result is go2_hop}))
    record = sweep_module.solve_summary("walk", "se3", 0.0, 0, {"max_iter": 3, "simulate": True})
    assert record["simulation"] == {"executed": True} and "simulate" not in seen
    assert "simulation" not in sweep_module.solve_summary("walk", "se3", 0.0, 0, {"max_iter": 3})
    assert options_hash({"simulate": True}) != options_hash({})

    asked = []
    monkeypatch.setattr(sweep_module, "sweep", lambda specs, database, options, **kwargs: asked.append(options) or
                        sweep_module.SweepStats(total=len(specs), skipped=len(specs)))
    monkeypatch.setattr(report, "render", lambda *args, **kwargs: [])
    assert cli.main(["study", "table", "--simulate", "--out", str(tmp_path), "--tasks", "walk", "--reps", "se3"]) == 0
    assert asked == [{"simulate": True}]


def test_report_cli(fixture_db, capsys):
    assert cli.main(["study", "report", str(fixture_db)]) == 0
    assert "table4.md" in capsys.readouterr().out
    assert cli.main(["study", "report", str(fixture_db / "nowhere")]) == 2
    assert cli.main(["study", "table", "--out", str(fixture_db), "--tasks", "no-such-task"]) == 2


def test_scheduler_without_dask_says_how_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(RuntimeError, match=r"lietraj\[dask\]"):
        sweep(grid(["walk"], ["se3"]), tmp_path / "s.sqlite", scheduler="tcp://127.0.0.1:1", runner=fake_runner)


# ---------------------------------------------------------------- real solves, end to end

def _check_real_rows(db):
    with Store(db) as store:
        rows = {r["representation"]: r for r in store.rows()}
    assert set(rows) == {"se3", "rpy"}
    for row in rows.values():
        assert row["run_status"] == "ok", row["error"]
        assert row["task"] == "sideflip" and row["robot"] == "go2" and row["iterations"] == 3
        assert row["obj_evals"] > 0 and row["jac_evals"] > 0 and "passed" in row["verify"]


def test_real_sweep_through_the_process_pool(tmp_path):
    progress = io.StringIO()
    specs = grid(["sideflip"], ["se3", "rpy"])
    stats = sweep(specs, tmp_path / "study.sqlite", options=REAL_OPTIONS, workers=2, progress=progress)
    assert (stats.finished, stats.failed, stats.interrupted) == (2, 0, False)
    assert "study: 2/2 done, 0 failed" in progress.getvalue() and "ETA" in progress.getvalue()
    _check_real_rows(tmp_path / "study.sqlite")
    assert sweep(specs, tmp_path / "study.sqlite", options=REAL_OPTIONS, workers=2, progress=None).skipped == 2
    assert [p.name for p in report.render(tmp_path)] == ["table3.md", "table3.csv"]
    table = (tmp_path / "table3.md").read_text()
    assert "| sideflip | se3 |" in table
    assert f"ran on {describe(environment())} (2 rows)" in table  # each row records where it ran


def test_real_run_over_the_time_limit_is_recorded(tmp_path):
    stats = sweep([RunSpec("sideflip", "se3")], tmp_path / "s.sqlite", timeout_s=0.3, workers=1, progress=None)
    assert stats.failed == 1
    with Store(tmp_path / "s.sqlite") as store:
        (row,) = store.rows()
    assert row["run_status"] == "timeout" and row["status"] == -5 and row["wall_time_s"] < 5


def test_real_sweep_through_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install 'lietraj[dask]')")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        stats = sweep(grid(["sideflip"], ["se3", "rpy"]), tmp_path / "study.sqlite", options=REAL_OPTIONS,
                      scheduler=cluster.scheduler_address, progress=None)
    assert (stats.finished, stats.failed) == (2, 0)
    _check_real_rows(tmp_path / "study.sqlite")


def test_reverify_replaces_each_kept_runs_report(tmp_path, go2_hop):
    """A run whose result file was kept is checked again with the current verifier; one without is counted."""
    from lietraj.io import save_result
    from lietraj.study.reverify import reverify
    from lietraj.study.sweep import result_file
    from lietraj.verify import verify

    result = go2_hop
    kept = result_file(tmp_path / "results", "walk", "se3", 0.0, 0, {})
    kept.parent.mkdir()
    save_result(result, kept)
    with Store(tmp_path / "study.sqlite") as store:
        store.put(_row("walk", "se3", 0.0, 0, verify={"passed": True, "stale": 1.0}))
        store.put(_row("walk", "rpy", 0.0, 0))
    assert reverify(tmp_path) == (1, 1)
    with Store(tmp_path / "study.sqlite") as store:
        rows = {r["representation"]: r for r in store.rows()}
    fresh = verify(result)
    assert "stale" not in rows["se3"]["verify"] and rows["se3"]["verify"]["failed"] == fresh["failed"]
    assert rows["se3"]["verify_code_version"] and "verify_code_version" not in rows["rpy"]


def test_the_study_solves_with_the_papers_settings(monkeypatch):
    """The study keeps STUDY_OPTIONS and waits for Ipopt's optimum, although lietraj's defaults (DEFAULT_OPTIONS,
    the verified stop) differ from them."""
    import lietraj.run
    from lietraj.nlp import DEFAULT_OPTIONS, STUDY_OPTIONS
    from lietraj.study.sweep import solve_summary

    seen = {}

    def fake_run_task(task, representation, sigma, seed, **options):
        seen.update(options)
        raise KeyboardInterrupt  # stop before summary()

    monkeypatch.setattr(lietraj.run, "run_task", fake_run_task)
    with pytest.raises(KeyboardInterrupt):
        solve_summary("sideflip", "se3", 0.0, 0, {"max_iter": 3, "dynamics": "node"})
    assert seen == {"defaults": STUDY_OPTIONS, "stop": "converged", "max_iter": 3, "dynamics": "node"}
    assert DEFAULT_OPTIONS != STUDY_OPTIONS and DEFAULT_OPTIONS.items() >= STUDY_OPTIONS.items()
