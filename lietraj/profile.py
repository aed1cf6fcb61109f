"""Where a callback's time goes, against the Pinocchio floor.

The floor of a callback is the time of the Pinocchio calls it makes, node by
node, run in a bare Python loop on the same states: what any Python
transcription on Pinocchio must spend. For the constraints (at a new point):
forward kinematics, reading the placements of the joints that carry contact
points (the fastest way we found: one ``data.oMi.tolist()`` per node, 0.06 us
per joint against 0.5 us for indexing ``data.oMi``), and RNEA with the contact
wrenches. For the Jacobian (after the constraints at the same point, whose
state it keeps): the RNEA derivatives with the contact wrenches and reading
the ``data.J`` they fill. The representation's own SE(3) calls (exp6, log6,
Jexp6, ...) are counted as ours, not as floor.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin

from .problem import Problem
from .timing import SectionTimer
from .transcription import Transcription
from .warmstart import initial_guess

SECTIONS = ("configure", "kinematics", "dynamics", "contacts", "integration")


def _floor_functions(t: Transcription, z: np.ndarray) -> dict[tuple[str, str], Any]:
    """Bare loops of the Pinocchio calls of the constraint and Jacobian callbacks, by (callback, section).

    The Jacobian callback follows the constraints at the same point (as Ipopt calls them), so its
    state (configurations, placements, wrenches) is the constraints' and its Pinocchio calls are
    the RNEA derivatives and the read of data.J they fill.
    """
    lay, ws = t.layout, t.workspace
    model = lay.model
    data = model.createData()
    t.constraints(z, np.zeros(t.n_constraints))
    q = ws.q.copy()
    fexts = []
    for k in range(lay.n_nodes):
        fext = pin.StdVec_Force()
        fext.extend([pin.Force.Zero() for _ in range(model.njoints)])
        for i, (_, joint) in enumerate(lay.force_slots):
            fext[joint] = pin.Force(ws.wrenches[k, i])
        fexts.append(fext)
    v, a = z[lay.vel_idx], z[lay.acc_idx]
    joints = lay.point_joints

    def kinematics_values():  # the reads are binding calls that copy out of Pinocchio: part of the floor
        for k in range(lay.n_nodes):
            pin.forwardKinematics(model, data, q[k])
            placements = data.oMi.tolist()
            _ = [placements[joint].homogeneous for joint in joints]

    # the velocities each node's RNEA passes use: v_k, and v_{k+1} too under the average dynamics
    velocities = [[v[k]] + ([v[k + 1]] if ws.average and k < lay.n_nodes - 1 else []) for k in range(lay.n_nodes)]

    def dynamics_values():
        for k in range(lay.n_nodes):
            for velocity in velocities[k]:
                pin.rnea(model, data, q[k], velocity, a[k], fexts[k])

    def dynamics_derivatives():
        for k in range(lay.n_nodes):
            for velocity in velocities[k]:
                pin.computeRNEADerivatives(model, data, q[k], velocity, a[k], fexts[k])
            _ = data.J

    return {
        ("constraints", "kinematics"): kinematics_values,
        ("constraints", "dynamics"): dynamics_values,
        ("jacobian", "dynamics"): dynamics_derivatives,
    }


def profile_problem(problem: Problem, repeats: int = 20, sigma: float = 1e-3, seed: int = 0) -> list[dict[str, Any]]:
    """Records (task, representation, callback, kind, time_s, spread_s, floor_s, ratio) of one problem.

    Times are medians over ``repeats`` calls at the warm start plus N(0, sigma^2)
    noise; ``spread_s`` is the interquartile range. ``kind`` is "total" or a
    section of the callback; floor and ratio are None where no floor applies.
    The floors and the callbacks are timed in turn, round after round, so that a
    change in the machine's load affects both alike and the ratios stay comparable.
    As in a solve, the constraints are evaluated at a new point (their kept state is
    dropped first) and the Jacobian at the point of the constraints just before.
    """
    timer = SectionTimer()
    t = Transcription(problem, timer=timer)
    z = initial_guess(t.layout, sigma=sigma, seed=seed)
    g, gradient = np.zeros(t.n_constraints), np.zeros(t.n_variables)

    def constraints_at_a_new_point():
        t.workspace.state_z = None
        t.constraints(z, g)

    callbacks = {
        "constraints": constraints_at_a_new_point,
        "jacobian": lambda: t.jacobian(z),
        "objective": lambda: t.cost(z),
        "gradient": lambda: t.cost_gradient(z, gradient),
    }
    floor_functions = _floor_functions(t, z)
    floor_times = {key: np.empty(repeats) for key in floor_functions}
    times = {name: np.empty(repeats) for name in callbacks}
    sections = {(name, s): np.empty(repeats) for name in callbacks for s in SECTIONS}
    for function in (*callbacks.values(), *floor_functions.values()):
        function()  # warm up
    for i in range(repeats):
        for key, function in floor_functions.items():
            tic = time.perf_counter()
            function()
            floor_times[key][i] = time.perf_counter() - tic
        for name, function in callbacks.items():
            timer.section_time.clear()
            tic = time.perf_counter()
            function()
            times[name][i] = time.perf_counter() - tic
            for s in SECTIONS:
                sections[name, s][i] = timer.section_time.get((name, s), 0.0)
    records = []

    def record(callback, kind, values, floor):
        median = float(np.median(values))
        floor_s = None if floor is None else float(np.median(floor))
        records.append(dict(
            task=problem.name, representation=problem.representation.name, callback=callback, kind=kind,
            time_s=median, spread_s=float(np.subtract(*np.percentile(values, [75, 25]))),
            floor_s=floor_s, ratio=None if floor_s is None else median / floor_s,
        ))

    for name in callbacks:
        evaluated = name in ("constraints", "jacobian")
        total_floor = sum(times for (callback, _), times in floor_times.items() if callback == name) if evaluated else None
        record(name, "total", times[name], total_floor)
        if evaluated:
            for s in SECTIONS:
                record(name, s, sections[name, s], floor_times.get((name, s)))
    return records


def format_records(records: list[dict[str, Any]]) -> str:
    """A readable table of profile records."""
    lines = [f"{'task':<10} {'repr':<6} {'callback':<12} {'kind':<12} {'time ms':>9} {'+-IQR':>7} {'floor ms':>9} {'ratio':>6}"]
    for r in records:
        floor = "" if r["floor_s"] is None else f"{r['floor_s'] * 1e3:9.3f}"
        ratio = "" if r["ratio"] is None else f"{r['ratio']:6.2f}"
        lines.append(f"{r['task']:<10} {r['representation']:<6} {r['callback']:<12} {r['kind']:<12} "
                     f"{r['time_s'] * 1e3:9.3f} {r['spread_s'] * 1e3:7.3f} {floor:>9} {ratio:>6}")
    return "\n".join(lines)
