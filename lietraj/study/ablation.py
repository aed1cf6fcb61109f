"""Beyond the paper: Table III's runs under each formulation choice (``lietraj study ablation``).

Each row of the ablation store is one (task, representation) under one form of
the force bound (:data:`lietraj.problem.FORCE_BOUND_FORMS`) with the reference
models' joint limits (the task files' ``[joint_limits]``) or example-robot-data's
(``stock_limits``), with the paper's node dynamics or another form
(:data:`lietraj.problem.DYNAMICS_FORMS`). The table puts a task's iterations under
every formulation beside each other, so that what the formulation moves can be
compared with what the representation moves.
"""

from __future__ import annotations

from typing import Any

from ..problem import DYNAMICS_FORMS, FORCE_BOUND_FORMS
from ..representations import REPRESENTATIONS
from ..tasks import STUDY_TASKS
from .rows import in_order, ran_ok

#: The study's formulation (the paper's): the norm form with the reference models' limits and the node dynamics.
STUDY_VARIANT = ("norm", False, "node")


def variant_of(row: dict) -> tuple[str, bool, str]:
    """(force bound, stock limits, dynamics) of a stored run (the study's where the row does not say)."""
    return (row.get("force_bound") or STUDY_VARIANT[0], bool(row.get("stock_limits", STUDY_VARIANT[1])),
            row.get("dynamics") or STUDY_VARIANT[2])


def ablation_variants(forms: list[str], dynamics: list[str]) -> list[tuple[str, bool, str]]:
    """The node dynamics under every force-bound form in ``forms`` with both limit sets; each other form of the
    dynamics in ``dynamics`` with the study's force bound and limits (one change from the study at a time)."""
    out = [(form, stock, "node") for stock in (False, True) for form in forms] if "node" in dynamics else []
    return out + [(*STUDY_VARIANT[:2], form) for form in dynamics if form != "node"]


def _label(variant: tuple[str, bool, str]) -> str:
    return f"{variant[0]}, {'stock' if variant[1] else 'ref.'}, {variant[2]}"


def latest_by_variant(rows: list[dict[str, Any]]) -> dict[tuple, dict]:
    """The most recent sigma = 0 row of each (task, representation, force bound, stock limits, dynamics); ``rows`` in store order."""
    out = {}
    for r in rows:
        if r["sigma"] == 0:
            out[(r["task"], r["representation"], *variant_of(r))] = r
    return out


def _success(r: dict) -> bool:
    return bool(ran_ok(r) and r.get("converged") and r.get("task_done"))


def _verified(r: dict) -> bool:
    return _success(r) and bool((r.get("verify") or {}).get("passed"))


def ablation_markdown(rows: list[dict[str, Any]], source: str = "") -> str:
    """The ablation table: iterations (and success) of each task x representation under each formulation,
    and per task the spread of se3's iterations over the formulations beside the spread over the representations."""
    runs = latest_by_variant(rows)
    tasks = in_order([k[0] for k in runs], STUDY_TASKS)
    reps = in_order([k[1] for k in runs], list(REPRESENTATIONS))
    variants = in_order([k[2:] for k in runs], ablation_variants(list(FORCE_BOUND_FORMS), list(DYNAMICS_FORMS)))
    header = "| task | repr. | " + " | ".join(_label(v) for v in variants) + " |"
    lines = [
        "# Ablation: Table III under each formulation choice",
        "",
        f"{len(runs)} runs{source}. Each cell: Ipopt iterations, then ✓ if the run converged and did the task, "
        "✗ if not, and v if `lietraj verify` passed it too. Columns: the force bound's form (norm: ||f|| <= F, the "
        "paper's; scaled: |f|^2 / F <= F; squared: |f|^2 <= F^2), the joint limits (ref.: the reference models' "
        "limits, the study's; stock: example-robot-data's) and the node dynamics (node: the paper's; average: "
        "lietraj's default, docs/verification.md).",
        "",
        header,
        "|---|---|" + "---:|" * len(variants),
    ]
    for task in tasks:
        for rep in reps:
            cells = []
            for v in variants:
                r = runs.get((task, rep, *v))
                cells.append("–" if r is None else f"{r.get('iterations', '–')} {'✓' if _success(r) else '✗'}{' v' if _verified(r) else ''}")
            lines.append(f"| {task} | {rep} | " + " | ".join(cells) + " |")
    lines += ["", "Spread of iterations per task, successful runs only: over the formulations (each representation), "
              "and over the representations under the study's formulation.", "",
              "| task | " + " | ".join(f"{rep}: over formulations" for rep in reps) + " | over representations (norm, ref., node) |",
              "|---|" + "---:|" * (len(reps) + 1)]
    for task in tasks:
        cells = []
        for rep in reps:
            its = [runs[(task, rep, *v)]["iterations"] for v in variants if (task, rep, *v) in runs and _success(runs[(task, rep, *v)])]
            cells.append(_range(its))
        its = [runs[(task, rep, *STUDY_VARIANT)]["iterations"] for rep in reps
               if (task, rep, *STUDY_VARIANT) in runs and _success(runs[(task, rep, *STUDY_VARIANT)])]
        lines.append(f"| {task} | " + " | ".join(cells) + f" | {_range(its)} |")
    return "\n".join(lines) + "\n"


def _range(values: list[int]) -> str:
    if not values:
        return "–"
    return f"{min(values)}–{max(values)} (x{max(values) / max(1, min(values)):.1f})" if len(values) > 1 else f"{values[0]}"

