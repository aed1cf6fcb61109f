"""``lietraj study reverify DIR``: check every stored run again with the current verifier.

A sweep keeps each run's result file in ``DIR/results`` (:func:`.sweep.result_file`);
the verifier can then improve without solving again. Each row's ``verify``
report is replaced by the current :func:`lietraj.verify.verify`'s, and
``verify_code_version`` records which code checked it (``code_version`` still
says which code solved it).
"""

from __future__ import annotations

from pathlib import Path

from ..io import load_result
from ..result import Result
from ..tasks import load_problem
from ..verify import verify
from .store import Store, code_version
from .sweep import result_file


def stored_result(folder: Path, row: dict) -> Path | None:
    """The kept result file of a stored run, or None: named with the run's formulation (an ablation run)
    or without it (a Table III or noise run, which keeps the study's)."""
    options = {key: row[key] for key in ("force_bound", "stock_limits", "dynamics") if key in row}
    for candidate in (result_file(folder, row["task"], row["representation"], row["sigma"], row["seed"], options),
                      result_file(folder, row["task"], row["representation"], row["sigma"], row["seed"], {})):
        if candidate.is_file():
            return candidate
    return None


def with_problem_facts(result: Result, row: dict) -> Result:
    """``result`` with the boundaries, friction coefficient and force limit of its task filled in where
    the file predates them (results written before lietraj kept them)."""
    if result.target_q is None or result.friction_coefficient is None:
        problem = load_problem(row["task"], row["representation"], stock_limits=bool(row.get("stock_limits", False)),
                               force_bound=row.get("force_bound"), dynamics=row.get("dynamics"))
        result.start_q, result.target_q = problem.start_q, problem.target_q
        result.friction_coefficient, result.force_limit = problem.mu, problem.force_limit
    return result


def reverify(study_dir: str | Path) -> tuple[int, int]:
    """Verify again every run of ``study_dir``'s store that kept its result file; (checked, without a file)."""
    study_dir = Path(study_dir)
    checked = missing = 0
    version = code_version()
    with Store(study_dir / "study.sqlite") as store:
        for row in store.rows(latest=False):
            if row.get("run_status") != "ok":
                continue
            path = stored_result(study_dir / "results", row)
            if path is None:
                missing += 1
                continue
            report = verify(with_problem_facts(load_result(path), row))
            store.put({**row, "verify": report, "verify_code_version": version})
            checked += 1
    return checked, missing
