"""Why a representation fails: its chart diagnostics over the iterations, from the study store.

Every run records, per iteration, the worst node's value of its
representation's chart diagnostics (:meth:`lietraj.representations.Representation.diagnostics`).
:func:`plot_diagnostics` draws them against iteration for a task's noise runs,
converged and failed runs apart; :func:`diagnostics_markdown` counts, for each
task and representation, how many failed and converged runs crossed each
figure's threshold (:data:`THRESHOLDS`) and when.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..representations import REPRESENTATIONS, get_representation
from .rows import in_order, ran_ok

#: Where each figure means the chart is in trouble (crossed when worse than the value):
#: a rotation within 0.3 rad of the se3 chart's fold at 2 pi; cond(Jexp6) 100, reached at about 1.98 pi;
#: a pitch within 0.1 rad of gimbal lock; cond(W) 100, a pitch within 0.02 rad of it; a quaternion shrunk to half its
#: unit length; neighbouring quaternions more than 90 deg apart on the sphere (the sign flipped);
#: quat3's free norm spread by a factor of 2 over the nodes.
THRESHOLDS = {
    "max_rotation_angle_rad": 2 * math.pi - 0.3,
    "max_jexp_condition": 1e2,
    "min_pitch_distance_rad": 0.1,
    "max_rate_condition": 1e2,
    "min_quaternion_norm": 0.5,
    "min_neighbour_alignment": 0.0,
    "quaternion_norm_spread": 2.0,
}


#: Each figure's direction ("max": larger is worse), from the representations.
WORSE = {name: worse for cls in REPRESENTATIONS.values() for name, worse in cls.diagnostic_worse.items()}


def _converged(r: dict) -> bool:
    return bool(ran_ok(r) and r.get("converged"))


def first_crossing(series: list[float], name: str) -> int | None:
    """The first iteration at which ``series`` is worse than the figure's threshold, or None."""
    values = np.asarray(series, dtype=float)
    crossed = values > THRESHOLDS[name] if WORSE[name] == "max" else values < THRESHOLDS[name]
    hits = np.flatnonzero(crossed)
    return int(hits[0]) if hits.size else None


def diagnostics_markdown(rows: list[dict[str, Any]], tasks: tuple[str, ...], source: str = "") -> str | None:
    """Per task, representation and figure: failed and converged runs that crossed the threshold, and when
    (None if no run of ``tasks`` carries diagnostics)."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        if r["task"] in tasks and r.get("diagnostics_series"):
            groups[(r["task"], r["representation"])].append(r)
    if not groups:
        return None
    lines = [
        "# Chart diagnostics: where each representation's failures start",
        "",
        f"Runs{source}. For each figure: how many failed (not converged) and converged runs crossed its threshold at some "
        "iteration, and the median first iteration of crossing among the failed runs. Thresholds: "
        + "; ".join(f"{name} {'>' if WORSE[name] == 'max' else '<'} {value:.3g}" for name, value in THRESHOLDS.items()) + ".",
        "",
        "| task | repr. | figure | failed runs crossing | first iteration (failed, median) | converged runs crossing | worst (failed, median) | worst (converged, median) |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for task in in_order([t for t, _ in groups], list(tasks)):
        for rep in in_order([p for t, p in groups if t == task], ["rpy", "quat1", "quat2", "quat3", "se3"]):
            runs = groups[(task, rep)]
            for name in get_representation(rep).diagnostic_worse:
                crossings = {}
                for converged in (False, True):
                    chosen = [r for r in runs if _converged(r) == converged]
                    hits = [first_crossing(r["diagnostics_series"].get(name, []), name) for r in chosen]
                    crossings[converged] = (sum(h is not None for h in hits), len(chosen), [h for h in hits if h is not None])
                failed_hits, failed_n, failed_at = crossings[False]
                conv_hits, conv_n, _ = crossings[True]
                cells = [f"{failed_hits}/{failed_n}", f"{np.median(failed_at):.0f}" if failed_at else "–", f"{conv_hits}/{conv_n}",
                         _median_worst(runs, name, False), _median_worst(runs, name, True)]
                lines.append(f"| {task} | {rep} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _median_worst(runs: list[dict], name: str, converged: bool) -> str:
    values = [r["diagnostics_worst"][name][0] for r in runs if _converged(r) == converged and name in (r.get("diagnostics_worst") or {})]
    return f"{np.median(values):.3g}" if values else "–"


def plot_diagnostics(rows: list[dict[str, Any]], task: str, path: str | Path) -> Path | None:
    """One figure for ``task``: a panel per (representation, figure), each run's worst-node value against
    iteration, converged runs in blue and failed runs in red, thresholds dashed. None if no run has a series."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in rows if r["task"] == task and r.get("diagnostics_series")]
    reps = in_order({r["representation"] for r in runs}, ["rpy", "quat1", "quat2", "quat3", "se3"])
    if not reps:
        return None
    fig, axes = plt.subplots(len(reps), 2, figsize=(11, 2.8 * len(reps)), squeeze=False)
    for row, rep in zip(axes, reps):
        names = list(get_representation(rep).diagnostic_worse)
        for ax, name in zip(row, names):
            for r in runs:
                if r["representation"] != rep:
                    continue
                series = np.asarray(r["diagnostics_series"].get(name, []), dtype=float)
                ax.plot(np.arange(series.size), series, color="tab:blue" if _converged(r) else "tab:red", alpha=0.35, linewidth=1)
            ax.axhline(THRESHOLDS[name], color="0.3", linestyle="--", linewidth=1)
            if name.endswith("condition") or name.endswith("spread"):
                ax.set_yscale("log")
            ax.set_title(f"{rep}: {name}", fontsize=10)
            ax.set_xlabel("Ipopt iteration", fontsize=9)
            ax.grid(True, alpha=0.3)
        for ax in row[len(names):]:
            ax.set_visible(False)
    fig.suptitle(f"{task}: chart diagnostics per iteration (worst node); blue converged, red failed; dashed: threshold", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
