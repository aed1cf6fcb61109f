"""The paper's claim on variable steps, tested (``lietraj study durations``).

The paper says that variable steps "did not improve performance or solution quality", judged at the
nodes. Each row of this store is one (task, representation) with the task file's own formulation, its
phase durations fixed (``free_durations`` None) or each free within +-``free_durations`` of the file's
(:func:`lietraj.tasks.load_problem`); quality counts the verifier's checks beyond the grid too.
"""

from __future__ import annotations

from typing import Any

from ..representations import REPRESENTATIONS
from ..tasks import STUDY_TASKS
from .rows import in_order, ran_ok

#: The study's six tasks and the verified flips.
DURATION_TASKS = STUDY_TASKS + ("g1-backflip-verified", "go2-sideflip-verified", "solo12-backflip-verified")
#: How far each phase's duration may move: +-30 % of the task file's.
FREE_FRACTION = 0.3


def _cell(row: dict | None) -> str:
    """Iterations, then ✓ (converged and task done) or ✗, and v where the verifier passed it too."""
    if row is None:
        return "–"
    if not ran_ok(row):
        return f"{row.get('run_status')}"
    done = bool(row.get("converged") and row.get("task_done"))
    verified = done and bool((row.get("verify") or {}).get("passed"))
    return f"{row.get('iterations')} {'✓' if done else '✗'}{' v' if verified else ''}"


def _total(row: dict | None) -> str:
    durations = (row or {}).get("phase_durations")
    return "–" if not durations or not ran_ok(row) else f"{sum(durations):.3f}"


def durations_markdown(rows: list[dict[str, Any]], source: str = "") -> str:
    """The table: per task and representation, the fixed and the free run's cells and total durations."""
    runs = {(r["task"], r["representation"], r.get("free_durations")): r for r in rows if r["sigma"] == 0}
    fractions = sorted({key[2] for key in runs if key[2]})
    tasks = in_order([key[0] for key in runs], DURATION_TASKS)
    reps = in_order([key[1] for key in runs], list(REPRESENTATIONS))
    header = "| task | repr. | fixed | " + " | ".join(f"free +-{f:.0%}" for f in fractions) + " | duration fixed, s | " + \
        " | ".join(f"duration free +-{f:.0%}, s" for f in fractions) + " |"
    lines = ["# Variable time: each task with its phase durations fixed and free", "",
             f"{len(runs)} runs{source}. Each cell: Ipopt iterations, then ✓ if the run converged and did the task, ✗ if "
             "not, and v if `lietraj verify` passed it too (the checks beyond the grid included). Free: every phase's "
             "duration a decision within that fraction of the task file's, at the same node count, the task file's "
             "formulation otherwise. Durations: the whole motion's.", "",
             header, "|---|---|" + "---:|" * (2 + 2 * len(fractions))]
    for task in tasks:
        for rep in reps:
            keys = [None, *fractions]
            if not any((task, rep, f) in runs for f in keys):
                continue
            cells = [_cell(runs.get((task, rep, f))) for f in keys] + [_total(runs.get((task, rep, f))) for f in keys]
            lines.append(f"| {task} | {rep} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
