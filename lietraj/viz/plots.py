"""A one-page summary plot of a result: base motion, torques against limits, contact forces; and the
simulated base beside the planned one (:func:`plot_simulation`).

Drawn on a bare :class:`matplotlib.figure.Figure` (Agg), so no GUI backend or pyplot state is involved.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib
import numpy as np
from matplotlib.figure import Figure
import pinocchio as pin

from lietraj.phases import TimeGrid
from lietraj.result import Result
from lietraj.robots import Robot, robot_of
from lietraj.terrain import Terrain

if TYPE_CHECKING:
    from lietraj.sim import SimulationReport


def body_turns(q: np.ndarray) -> np.ndarray:
    """(N, 3) rotation accumulated about the base's own x, y, z axes since node 0 (rad): the running sum of
    log3(R_k^T R_k+1). Chart-free: no Euler angles, so no gimbal lock; a back-flip shows as -2 pi about y
    and a turn in place as a change about z, whatever the other axes do.

    Parameters
    ----------
    q : (N, nq) array
        Pinocchio configurations (quaternion x, y, z, w in ``q[:, 3:7]``).
    """
    rotations = [pin.Quaternion(qk[3:7]).normalized().matrix() for qk in q]
    steps = [pin.log3(r0.T @ r1) for r0, r1 in zip(rotations, rotations[1:])]
    return np.vstack([np.zeros(3), np.cumsum(steps, axis=0)]) if steps else np.zeros((len(q), 3))


def tilt(q: np.ndarray) -> np.ndarray:
    """(N,) angle between the base's z axis and the world vertical (rad): 0 upright, pi upside down."""
    return np.array([np.arccos(np.clip(pin.Quaternion(qk[3:7]).normalized().matrix()[2, 2], -1.0, 1.0)) for qk in q])


def verdict(result: Result) -> str:
    """The plan's three verdicts in words: converged, task done, verified (with the worst failed checks)."""
    if not result.converged:
        return f"NOT converged (status {result.status})"
    done = {True: "task done", False: "task NOT done", None: "task not judged"}[result.task_done]
    if not result.verify:
        return f"converged, {done}, not verified (no verifier report)"
    if result.verify.get("passed"):
        return f"converged, {done}, verified"
    failed = list(result.verify.get("failed", []))
    more = f" and {len(failed) - 3} more" if len(failed) > 3 else ""
    return f"converged, {done}, verification FAILED: {', '.join(failed[:3])}{more}"


def _spans(times: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals where ``mask`` holds, each node over its hold (:class:`~lietraj.phases.TimeGrid`), cut at the ends."""
    edges = np.concatenate([[times[0]], TimeGrid(times).hold_starts[1:], [times[-1]]])
    padded = np.concatenate([[False], mask, [False]]).astype(int)
    starts, stops = np.flatnonzero(np.diff(padded) == 1), np.flatnonzero(np.diff(padded) == -1)
    return [(edges[a], edges[b]) for a, b in zip(starts, stops)]


def plot_result(result: Result, path: str | os.PathLike, top_joints: int = 6, robot: Robot | None = None) -> Path:
    """Write a PNG summary of ``result``.

    Panels, over time: base position (on terrain, with the terrain's height under the base); base orientation (:func:`body_turns` and :func:`tilt`); joint
    torques as a fraction of their effort limits (the ``top_joints`` closest to
    their limit are named); vertical contact force per contact group; and the
    contact schedule per group. Flight phases (no contact) are shaded grey.
    Pass ``robot`` for a robot of your own (study robots are found by name).
    """
    robot = robot or robot_of(result)
    t = result.times
    groups = {
        g: [result.contact_names.index(n) for n in names if n in result.contact_names]
        for g, names in robot.contact_groups.items()
    }
    groups = {g: idx for g, idx in groups.items() if idx}
    flight = _spans(t, ~result.in_contact.any(axis=1))
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]

    fig = Figure(figsize=(10, 12))  # Agg canvas, no pyplot state
    axes = fig.subplots(
        5, 1, sharex=True, gridspec_kw={"height_ratios": [1, 1, 1.3, 1.2, 0.2 + 0.12 * len(groups)]}
    )
    ax_pos, ax_rot, ax_tau, ax_force, ax_gait = axes
    fig.suptitle(
        f"{result.task} · {result.robot} · {result.representation} — {result.iterations} iterations, "
        f"{result.wall_time_s:.1f} s\n{verdict(result)}",
        fontsize=13,
    )

    for i, axis in enumerate("xyz"):
        ax_pos.plot(t, result.q[:, i], label=axis)
    ax_pos.set(title="Base position", ylabel="position [m]")
    terrain = Terrain.from_dict(result.terrain)
    if not terrain.flat:  # the terrain's profile under the base's path (x, y over time)
        under = terrain.height(result.q[:, :2])[0]
        ax_pos.fill_between(t, min(float(under.min()), 0.0) - 0.05, under, color="#c9b89b", alpha=0.6, zorder=1,
                            label="terrain under the base")
        ax_pos.set_title("Base position, and the terrain's height under it")

    turns = np.degrees(body_turns(result.q))
    for i, axis in enumerate("xyz"):
        ax_rot.plot(t, turns[:, i], label=f"turned about body {axis}")
    ax_rot.plot(t, np.degrees(tilt(result.q)), color="0.3", ls="--", label="tilt from upright")
    ax_rot.set(title="Base orientation: rotation accumulated about the body axes, and tilt (no Euler angles)", ylabel="angle [deg]")

    limits = np.asarray(robot.model.effortLimit[6:], dtype=float)
    valid = np.isfinite(limits) & (limits > 0) & (limits < 1e10)
    ratio = np.abs(result.tau) / np.where(valid, limits, np.nan)
    peak = np.nan_to_num(np.nanmax(ratio, axis=0, initial=0.0), nan=0.0)
    named = set(np.argsort(-peak)[:top_joints])
    names = list(robot.model.names[2:])
    if len(names) != ratio.shape[1]:
        names = [f"joint {j}" for j in range(ratio.shape[1])]
    for j in range(ratio.shape[1]):
        if j in named:
            ax_tau.plot(t, ratio[:, j], lw=1.4, label=f"{names[j]} (peak {peak[j]:.2f})")
        else:
            ax_tau.plot(t, ratio[:, j], lw=0.6, color="0.7")
    ax_tau.axhline(1.0, color="red", ls="--", lw=1.2, label="limit")
    ax_tau.set(
        title=f"Joint torques / effort limit (the {len(named)} highest named, others grey)", ylabel="|τ| / limit [-]"
    )
    ax_tau.set_ylim(0, max(1.1, float(np.nanmax(ratio, initial=0.0)) * 1.05))

    for c, (group, idx) in enumerate(groups.items()):
        ax_force.plot(t, result.forces[:, idx, 2].sum(axis=1), color=colours[c % len(colours)], label=group)
    ax_force.set(title="Vertical contact force per contact group", ylabel="force [N]")

    for c, idx in enumerate(groups.values()):
        bars = [(a, b - a) for a, b in _spans(t, result.in_contact[:, idx].any(axis=1))]
        ax_gait.broken_barh(bars, (c - 0.4, 0.8), color=colours[c % len(colours)])
    ax_gait.set_yticks(range(len(groups)), list(groups))
    ax_gait.set_ylim(len(groups) - 0.5, -0.5)
    ax_gait.set(title="Contact phases", xlabel="time [s]")

    for ax in axes:
        for i, (a, b) in enumerate(flight):
            ax.axvspan(a, b, color="0.85", zorder=0, label="flight" if i == 0 and ax is ax_force else None)
        ax.grid(True, alpha=0.3)
        if ax is not ax_gait:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    ax_gait.set_xlim(t[0], t[-1])

    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    return path


def plot_simulation(result: Result, report: SimulationReport, path: str | os.PathLike) -> Path:
    """Write a PNG of the simulated base beside the planned one (:func:`lietraj.simulate`'s ``report``).

    Panels, over time: base position (plan dashed, simulation solid); rotation accumulated about the body
    axes (:func:`body_turns`, so a flip's pitch reads as its turn); the base's position and rotation error to
    the plan at the node times, against the "executed" limits. Flight phases are shaded grey, the plan's end
    is a vertical line (the simulation holds its last node after it).
    """
    from lietraj.sim import EXECUTED

    t_plan, t_sim = result.times, np.r_[result.times[0], report.times]
    q_sim = np.vstack([result.q[:1], report.q])  # the simulation starts at the plan's first configuration
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    fig = Figure(figsize=(10, 9))
    ax_pos, ax_rot, ax_err = fig.subplots(3, 1, sharex=True)
    verdict_text = "executed" if report.executed else "NOT executed: " + ", ".join(report.failed)
    fig.suptitle(f"{result.task} · {result.robot} — plan (dashed) and MuJoCo (solid)\n{verdict_text}"
                 + (f"\nfell: {report.fall_reason}" if report.fell else ""), fontsize=12)
    for ax, title, ylabel, plan, sim in (
            (ax_pos, "Base position", "position [m]", result.q[:, :3], q_sim[:, :3]),
            (ax_rot, "Base rotation accumulated about the body axes", "angle [deg]",
             np.degrees(body_turns(result.q)), np.degrees(body_turns(q_sim)))):
        for i, axis in enumerate("xyz"):
            ax.plot(t_plan, plan[:, i], color=colours[i], ls="--", lw=1.2)
            ax.plot(t_sim, sim[:, i], color=colours[i], lw=1.4, label=axis)
        ax.set(title=title, ylabel=ylabel)
    ax_err.plot(t_plan, report.node_position_error, color=colours[0], label="position [m]")
    ax_err.plot(t_plan, report.node_rotation_error, color=colours[1], label="rotation [rad]")
    ax_err.axhline(EXECUTED["final_position_m"], color=colours[0], ls=":", lw=1, label="limits at the end")
    ax_err.axhline(EXECUTED["final_rotation_rad"], color=colours[1], ls=":", lw=1)
    ax_err.set(title="Base error to the plan at the node times", ylabel="error", xlabel="time [s]")
    for ax in (ax_pos, ax_rot, ax_err):
        for a, b in _spans(t_plan, ~result.in_contact.any(axis=1)):
            ax.axvspan(a, b, color="0.85", zorder=0)
        ax.axvline(t_plan[-1], color="0.4", lw=1)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    return path
