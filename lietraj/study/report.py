"""Table III, Table IV and Fig. 3 from the results store alone (no solving).

Rows are the most recently finished run of each (task, representation, sigma,
seed) under the study's formulation. Table III uses the sigma = 0 rows, Table IV,
Fig. 3 and the chart diagnostics the sigma > 0 rows; a store with sigma = 0 rows
under several formulations also gets the ablation table (:mod:`.ablation`).
"""

from __future__ import annotations

import csv
import math
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..environment import describe
from ..representations import REPRESENTATIONS
from ..tasks import STUDY_TASKS
from .ablation import STUDY_VARIANT, ablation_markdown, variant_of
from .diagnostics import diagnostics_markdown, plot_diagnostics
from .durations import durations_markdown
from .rows import in_order, ran_ok
from .store import Store

DATABASE = "study.sqlite"
TABLE3_COLUMNS = (
    "task", "representation", "cost", "iterations", "obj_evals", "jacobian_evals", "success", "converged",
    "task_done", "flip_angle_rad", "verified", "failed_checks", "drift_position_m", "drift_rotation_rad", "wall_time_s",
    "time_per_iteration_s", "run_status", "status", "message", "error",
)
#: Table III's columns from the MuJoCo simulation, for stores whose rows carry one (``lietraj study table --simulate``).
SIMULATION_COLUMNS = ("executed", "sim_fell", "sim_final_position_m", "sim_final_rotation_rad")
_HEADERS = ("task", "repr.", "cost", "iter.", "obj. evals", "Jac. evals", "success", "converged", "task done",
            "flip (deg)", "verified", "drift (mm)", "wall (s)", "s / iter.", "note")


def table3_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The Table III record of each sigma = 0 run: the paper's columns plus ours (:data:`TABLE3_COLUMNS`)."""
    runs = {(r["task"], r["representation"]): r for r in rows if r["sigma"] == 0}
    tasks = in_order([t for t, _ in runs], STUDY_TASKS)
    reps = in_order([p for _, p in runs], list(REPRESENTATIONS))
    out = []
    for task in tasks:
        for rep in reps:
            r = runs.get((task, rep))
            if r is None:
                continue
            ok, iterations = ran_ok(r), r.get("iterations")
            out.append(dict(
                task=task, representation=rep, cost=r.get("cost"), iterations=iterations, obj_evals=r.get("obj_evals"),
                jacobian_evals=(r["grad_evals"] + r["jac_evals"]) if ok else None,
                success=bool(ok and r.get("converged") and r.get("task_done")), converged=bool(ok and r.get("converged")),
                task_done=bool(ok and r.get("task_done")), flip_angle_rad=r.get("flip_angle_rad"),
                verified=(r.get("verify") or {}).get("passed") if ok else None,
                failed_checks=" ".join((r.get("verify") or {}).get("failed") or []) if ok else None,
                drift_position_m=(r.get("verify") or {}).get("drift_position_m") if ok else None,
                drift_rotation_rad=(r.get("verify") or {}).get("drift_rotation_rad") if ok else None,
                wall_time_s=r.get("wall_time_s"),
                time_per_iteration_s=r["wall_time_s"] / iterations if ok and iterations else None,
                run_status=r.get("run_status"), status=r.get("status"), message=r.get("message"), error=r.get("error"),
                **_simulation_cells(r.get("simulation") if ok else None),
            ))
    return out


def _simulation_cells(simulation: dict | None) -> dict[str, Any]:
    """:data:`SIMULATION_COLUMNS` of a run's simulation summary; none for a row without one."""
    if simulation is None:
        return {}
    return dict(executed=simulation["executed"], sim_fell=simulation.get("fell"),
                sim_final_position_m=simulation.get("final_position_m"), sim_final_rotation_rad=simulation.get("final_rotation_rad"))


def _fmt(value: Any, spec: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(value, spec)


def _note(r: dict) -> str:
    """Why a run did not succeed: the error's last line, or Ipopt's message."""
    if r["run_status"] != "ok":
        lines = (r["error"] or "").strip().splitlines()
        return f"{r['run_status']}: {lines[-1] if lines else ''}"
    if not r["converged"]:
        return r["message"] or ""
    failed = (r.get("failed_checks") or "").split()
    return f"not verified: {', '.join(failed[:3])}{', ...' if len(failed) > 3 else ''}" if failed else ""


def table3_markdown(records: list[dict[str, Any]], source: str = "") -> str:
    """Table III as Markdown, with a success count per representation; an "executed" column after "verified"
    when some row carries a simulation."""
    simulated = any("executed" in r for r in records)
    headers = _HEADERS[:11] + ("executed",) + _HEADERS[11:] if simulated else _HEADERS
    lines = [
        "# Table III: the six tasks, each representation, no warm-start noise",
        "",
        f"{len(records)} runs{source}. Success = converged and the task done (for the flips: a full turn; for the handstand: the base upside down). "
        "Jacobian evaluations = objective-gradient plus constraint-Jacobian calls. Verified = every check of "
        "`lietraj.verify` within its tolerance (docs/verification.md; the failed checks are in table3.csv); drift = the "
        "largest gap between the representation's own integration of the base and the exact rigid-body motion."
        + (" Executed = run in MuJoCo under `lietraj simulate`'s default controller, its verdict "
           "(docs/simulation.md; its final errors are in table3.csv); – where the run was not simulated." if simulated else ""),
        "",
        "| " + " | ".join(headers) + " |",
        "|" + "|".join("---" if i < 2 else "---:" for i in range(len(headers) - 1)) + "|---|",
    ]
    for r in records:
        flip = None if r["flip_angle_rad"] is None else math.degrees(r["flip_angle_rad"])
        cells = [r["task"], r["representation"], _fmt(r["cost"], ".4g"), _fmt(r["iterations"]), _fmt(r["obj_evals"]),
                 _fmt(r["jacobian_evals"]), _fmt(r["success"]), _fmt(r["converged"]), _fmt(r["task_done"]),
                 _fmt(flip, ".0f"), _fmt(r["verified"]), *([_fmt(r.get("executed"))] if simulated else []), _fmt(None if r["drift_position_m"] is None else 1e3 * r["drift_position_m"], ".1f"),
                 _fmt(r["wall_time_s"], ".1f"), _fmt(r["time_per_iteration_s"], ".2f"),
                 _note(r).replace("|", "/")]
        lines.append("| " + " | ".join(cells) + " |")
    by_rep: dict[str, list] = defaultdict(list)
    for r in records:
        by_rep[r["representation"]].append(r)
    lines += ["", "| repr. | success | converged |", "|---|---:|---:|"]
    for rep, rs in by_rep.items():
        lines.append(f"| {rep} | {sum(r['success'] for r in rs)}/{len(rs)} | {sum(r['converged'] for r in rs)}/{len(rs)} |")
    return "\n".join(lines) + "\n"


def write_table3(rows: list[dict[str, Any]], out_dir: str | Path, source: str = "") -> list[Path]:
    """Write ``table3.md`` and ``table3.csv`` into ``out_dir``."""
    out_dir = Path(out_dir)
    records = table3_rows(rows)
    (out_dir / "table3.md").write_text(table3_markdown(records, source))
    with open(out_dir / "table3.csv", "w", newline="") as handle:
        simulated = SIMULATION_COLUMNS if any("executed" in r for r in records) else ()
        writer = csv.DictWriter(handle, fieldnames=TABLE3_COLUMNS + simulated, restval="")
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in records)
    return [out_dir / "table3.md", out_dir / "table3.csv"]


def noise_groups(rows: list[dict[str, Any]]) -> tuple[list[str], list[str], list[float], dict[tuple, list[dict]]]:
    """Tasks, representations, sigmas (in order) and the runs of each (task, representation, sigma), sigma > 0."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        if r["sigma"] > 0:
            groups[(r["task"], r["representation"], r["sigma"])].append(r)
    tasks = in_order([k[0] for k in groups], STUDY_TASKS)
    reps = in_order([k[1] for k in groups], list(REPRESENTATIONS))
    sigmas = sorted({k[2] for k in groups})
    return tasks, reps, sigmas, groups


def converged_iterations(runs: list[dict]) -> list[int]:
    return [r["iterations"] for r in runs if ran_ok(r) and r.get("converged")]


def table4_markdown(rows: list[dict[str, Any]], source: str = "") -> str:
    """Table IV as Markdown per task x repr. x sigma: convergence rate, task rate, the rate of runs that did
    the task and passed :func:`lietraj.verify`, iterations to convergence, and the representation's drift."""
    tasks, reps, sigmas, groups = noise_groups(rows)
    n_runs = sum(len(v) for v in groups.values())
    n_failed = sum(not ran_ok(r) for v in groups.values() for r in v)
    header = "| task | repr. | " + " | ".join(f"σ = {s:g}" for s in sigmas) + " |"
    rule = "|---|---|" + "---:|" * len(sigmas)

    def table(title: str, cell) -> list[str]:
        lines = ["", f"## {title}", "", header, rule]
        for task in tasks:
            for rep in reps:
                cells = [cell(groups.get((task, rep, s), [])) for s in sigmas]
                lines.append(f"| {task} | {rep} | " + " | ".join(cells) + " |")
        return lines

    def rate(predicate):
        def cell(runs):
            if not runs:
                return "–"
            k = sum(bool(predicate(r)) for r in runs)
            return f"{100 * k / len(runs):.0f}% ({k}/{len(runs)})"
        return cell

    def iterations(runs):
        its = converged_iterations(runs)
        if not its:
            return "–"
        p25, p50, p75 = np.percentile(its, [25, 50, 75])
        return f"{p50:.0f} [{p25:.0f}–{p75:.0f}]"

    def drift(runs):
        values = [1e3 * r["verify"]["drift_position_m"] for r in runs
                  if ran_ok(r) and r.get("converged") and (r.get("verify") or {}).get("drift_position_m") is not None]
        return f"{np.median(values):.1f} [{max(values):.1f}]" if values else "–"

    lines = [
        "# Table IV: robustness to warm-start noise",
        "",
        f"{n_runs} runs{source}: zero-mean Gaussian noise of standard deviation σ added to the warm start, "
        f"seeded replicates. {n_failed} runs ended in an error or the time limit; they count as not converged.",
    ]
    lines += table("Rate of convergence to a feasible point", rate(lambda r: ran_ok(r) and r.get("converged")))
    lines += table("Rate of doing the task (converged and the task done)",
                   rate(lambda r: ran_ok(r) and r.get("converged") and r.get("task_done")))
    lines += table("Rate of doing the task and passing every check of `lietraj.verify` (beyond the paper)",
                   rate(lambda r: ran_ok(r) and r.get("converged") and r.get("task_done") and (r.get("verify") or {}).get("passed")))
    lines += table("Iterations to convergence: median [25th–75th percentile], converged runs", iterations)
    lines += table("Drift of the representation's integration (mm, median [largest]), converged runs (beyond the paper)", drift)
    return "\n".join(lines) + "\n"


def plot_fig3(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Fig. 3: iterations to convergence against sigma (log axis), median and 25-75 % band, a panel per task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks, reps, sigmas, groups = noise_groups(rows)
    colours = {rep: plt.get_cmap("tab10")(i) for i, rep in enumerate(REPRESENTATIONS)}
    ncols = min(len(tasks), 2) or 1
    nrows = max(1, math.ceil(len(tasks) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 4 * nrows), squeeze=False)
    for ax in axes.flat[len(tasks):]:
        ax.set_visible(False)
    for ax, task in zip(axes.flat, tasks):
        if not any(converged_iterations(groups.get((task, rep, s), [])) for rep in reps for s in sigmas):
            ax.text(0.5, 0.5, "no run converged", transform=ax.transAxes, ha="center", va="center", fontsize=12, color="0.4")
            ax.set_yticks([])
        for j, rep in enumerate(reps):
            dodge = 10 ** (0.04 * (j - (len(reps) - 1) / 2))  # spread the representations a little on the log axis
            xs, med, low, high = [], [], [], []
            for s in sigmas:
                its = converged_iterations(groups.get((task, rep, s), []))
                if its:
                    p25, p50, p75 = np.percentile(its, [25, 50, 75])
                    xs.append(s * dodge), med.append(p50), low.append(p25), high.append(p75)
            colour = colours.get(rep)
            ax.plot(xs, med, "o-", color=colour, label=rep, linewidth=2)
            if xs:
                ax.fill_between(xs, low, high, color=colour, alpha=0.2, linewidth=0)
        ax.set_xscale("log")
        ax.set_title(task, fontsize=13)
        ax.set_xlabel("warm-start noise σ", fontsize=11)
        ax.set_ylabel("iterations to convergence", fontsize=11)
        ax.grid(True, alpha=0.3)
        if sigmas:
            ax.set_xticks(sigmas, [f"{s:g}" for s in sigmas])
            ax.set_xlim(min(sigmas) / 3, max(sigmas) * 3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels) or 1, fontsize=11, frameon=False)
    fig.suptitle("Iterations to convergence vs warm-start noise\n(median; band: 25th–75th percentile; converged runs only)",
                 fontsize=13)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_noise(rows: list[dict[str, Any]], out_dir: str | Path, source: str = "") -> list[Path]:
    """Write ``table4.md`` and ``fig3.png`` into ``out_dir``."""
    out_dir = Path(out_dir)
    (out_dir / "table4.md").write_text(table4_markdown(rows, source))
    return [out_dir / "table4.md", plot_fig3(rows, out_dir / "fig3.png")]


def _source(database: Path, rows: list[dict]) -> str:
    versions = sorted({r.get("code_version") or "?" for r in rows})
    return (f" from `{database.name}` (code {', '.join(versions)}), rendered {time.strftime('%Y-%m-%d %H:%M')}; "
            f"{environments(rows)}")


def environments(rows: list[dict]) -> str:
    """Where the rows ran: each environment (:func:`lietraj.environment.describe`) with its row count."""
    counts = Counter(describe(r["environment"]) if r.get("environment") else "not recorded (rows of an older lietraj)"
                     for r in rows)
    return "ran on " + "; ".join(f"{where} ({count} rows)" for where, count in counts.most_common())


#: The tasks whose chart diagnostics get a figure and a table (the flips, where representations fail).
DIAGNOSTIC_TASKS = ("backflip", "sideflip")


def render(out_dir: str | Path, database: str | Path | None = None,
           which: tuple[str, ...] = ("table3", "noise", "ablation", "durations")) -> list[Path]:
    """Render the reports of ``which`` from the store (default ``out_dir/study.sqlite``); returns the files written.

    A report with no rows (no sigma = 0 runs for Table III, no sigma > 0 runs for
    Table IV / Fig. 3 and the chart diagnostics, no rows with a formulation
    option for the ablation, no free-duration rows for the durations table) is skipped. Rows with free
    durations are the durations table's only.
    """
    out_dir = Path(out_dir)
    database = Path(database) if database else out_dir / DATABASE
    if not database.is_file():
        raise FileNotFoundError(f"no results store {database}")
    with Store(database) as store:
        every_row = store.rows(latest=False)
    every_row, timed = [r for r in every_row if not r.get("free_durations")], [r for r in every_row if r["sigma"] == 0]
    latest = {(r["task"], r["representation"], r["sigma"], r["seed"]): r for r in every_row if variant_of(r) == STUDY_VARIANT}
    rows = list(latest.values())  # the tables are the study's formulation's; other variants are the ablation's
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    table3 = [r for r in rows if r["sigma"] == 0]
    noise = [r for r in rows if r["sigma"] > 0]
    if "table3" in which and table3:
        written += write_table3(table3, out_dir, _source(database, table3))
    if "noise" in which and noise:
        written += write_noise(noise, out_dir, _source(database, noise))
        text = diagnostics_markdown(noise, DIAGNOSTIC_TASKS, _source(database, noise))
        if text is not None:
            (out_dir / "diagnostics.md").write_text(text)
            written.append(out_dir / "diagnostics.md")
        for task in DIAGNOSTIC_TASKS:
            figure = plot_diagnostics(noise, task, out_dir / f"diagnostics-{task}.png")
            written += [figure] if figure else []
    ablation = [r for r in every_row if r["sigma"] == 0]
    if "ablation" in which and len({variant_of(r) for r in ablation}) > 1:
        (out_dir / "ablation.md").write_text(ablation_markdown(ablation, _source(database, ablation)))
        written.append(out_dir / "ablation.md")
    if "durations" in which and any(r.get("free_durations") for r in timed):
        (out_dir / "durations.md").write_text(durations_markdown(timed, _source(database, timed)))
        written.append(out_dir / "durations.md")
    return written
