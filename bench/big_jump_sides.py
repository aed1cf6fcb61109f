"""The big jump's NLP beside the reference's: robot models, node counts, rows at the warm start, and swaps.

Step 2 of two (step 1, bench/big_jump_reference_dump.py, dumps the reference's NLP at its warm start to
JSON with the reference's own venv). This script, with lietraj's venv, from the project root:

    PYTHONPATH=$PWD python bench/big_jump_sides.py --reference-json /tmp/bigjump/reference.json [--swaps]

prints (a) the robot models: the reference's Talos URDF (read from its checkout) against the model
lietraj's study loads (example-robot-data's Talos with the task file's [joint_limits]); (b) the two NLPs
by row kind: counts, bounds, violation at each one's warm start; and with ``--swaps`` (c) se3's Ipopt
iterations under the study's settings (``STUDY_OPTIONS``, as ``lietraj study table``) with one of the
reference's differences swapped into lietraj's big jump at a time, then combined. The task-file
variants are written to --workdir; the row and warm-start swaps are made here on lietraj's
transcription (a script-local row kind, bounds, the warm-start vector), lietraj itself unchanged.
Nothing of the reference's code is copied: its URDF is read as a model, its NLP from the dump.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from lietraj.constraints import KINDS
from lietraj.constraints.base import Constraint, add_diagonal
from lietraj.constraints.boundaries import Boundaries
from lietraj.constraints.force_rate import free_intervals, leaving_pairs
from lietraj.layout import Rows
from lietraj.nlp import STUDY_OPTIONS, solve
from lietraj.tasks import load_problem
from lietraj.transcription import Transcription
from lietraj.urdf import robots_directory, urdf_model
from lietraj.warmstart import initial_guess

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "problems/big-jump.toml"
REFERENCE = Path(os.environ.get("LIETRAJ_REFERENCE", Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "lietraj-reference"))
REF_TALOS = REFERENCE / "se3_trajopt/src/robots/talos/talos"
REF_URDF = REF_TALOS / "urdf/talos.urdf"
#: the reference's contact frames (its TalosWrapper) by lietraj's group names, in its order
REF_GROUPS = {"left_foot": ["left_mm", "left_mp", "left_pp", "left_pm"], "right_foot": ["right_mm", "right_mp", "right_pp", "right_pm"],
              "left_hand": ["gripper_left_inner_single_link"], "right_hand": ["gripper_right_inner_single_link"]}


def fmt(x, digits=4):
    return np.array2string(np.asarray(x, dtype=float), precision=digits, suppress_small=True, separator=" ", max_line_width=200)


# ---------------------------------------------------------------------------------------------- (a) models
def compare_models(ref: dict) -> None:
    problem = load_problem(TASK, "se3")
    robot, model = problem.robot, problem.robot.model
    stock = load_problem(TASK, "se3", stock_limits=True).robot.model
    ref_model = urdf_model(REF_URDF)
    print("## (a) Robot models: the reference's talos.urdf against lietraj's study Talos (example-robot-data's talos_full_v2.urdf)\n")
    print(f"reference: {REF_URDF.relative_to(REFERENCE)}: nq {ref_model.nq}, nv {ref_model.nv}, total mass {pin.computeTotalMass(ref_model):.6f} kg")
    print(f"lietraj:   {robot.urdf_path.name} (finger joints locked): nq {model.nq}, nv {model.nv}, total mass {pin.computeTotalMass(model):.6f} kg")
    extra = [n for n in model.names[1:] if not ref_model.existJointName(n) and n != "root_joint"]
    print(f"joints lietraj has and the reference not: {extra} (the reference's URDF has the grippers as fixed links)")
    # per joint: the inertia each joint carries, with lietraj's gripper joints locked at the stance
    locked = pin.buildReducedModel(model, [model.getJointId(n) for n in extra], problem.start_q)
    worst = []
    for j in range(1, locked.njoints):
        name = locked.names[j]
        r = ref_model.getJointId("floating_base_joint" if name == "root_joint" else name)
        a, b = locked.inertias[j], ref_model.inertias[r]
        worst.append((name, abs(a.mass - b.mass), np.abs(a.lever - b.lever).max(), np.abs(a.inertia - b.inertia).max()))
    differ = [w for w in worst if max(w[1:]) > 1e-9]
    print(f"per-joint inertias (lietraj's grippers locked; 31 bodies): equal to 1e-9 except {len(differ)}:")
    for name, dm, dc, di in differ:
        print(f"  {name}: |dm| {dm:.2e} kg, |d lever| {dc:.2e} m, |d I| {di:.2e} kg m^2")
    # limits, joint by joint, with the task file's overrides and without
    for label, m in (("with the task file's [joint_limits]", model), ("stock (--stock-limits)", stock)):
        rows = []
        for j in range(2, m.njoints):
            name = m.names[j]
            if not ref_model.existJointName(name):
                continue
            r = ref_model.joints[ref_model.getJointId(name)]
            jm = m.joints[j]
            pairs = {"lower": (m.lowerPositionLimit[jm.idx_q], ref_model.lowerPositionLimit[r.idx_q]),
                     "upper": (m.upperPositionLimit[jm.idx_q], ref_model.upperPositionLimit[r.idx_q]),
                     "velocity": (m.velocityLimit[jm.idx_v], ref_model.velocityLimit[r.idx_v]),
                     "effort": (m.effortLimit[jm.idx_v], ref_model.effortLimit[r.idx_v])}
            rows += [f"  {name} {k}: lietraj {a:g}, reference {b:g}" for k, (a, b) in pairs.items() if abs(a - b) > 1e-9]
        print(f"joint limits, lietraj {label}: {len(rows)} differ" + (":" if rows else ""))
        print("\n".join(rows))
    for name in extra:
        jm = model.joints[model.getJointId(name)]
        print(f"  (lietraj only) {name}: [{model.lowerPositionLimit[jm.idx_q]:g}, {model.upperPositionLimit[jm.idx_q]:g}] rad, "
              f"{model.velocityLimit[jm.idx_v]:g} rad/s, {model.effortLimit[jm.idx_v]:g} N m")

    # contact points: in their parent joint's frame and relative to the sole frame, at each one's stance
    print("\ncontact points (position in the ankle-roll / arm_7 joint frame; relative to the sole frame {left,right}_sole_link):")
    ref_data, data = ref_model.createData(), model.createData()
    q_ref = np.array(ref["stance"]["start_q"])
    pin.framesForwardKinematics(ref_model, ref_data, q_ref)
    pin.framesForwardKinematics(model, data, problem.start_q)
    lt_groups = {g: list(robot.contact_groups[g]) for g in REF_GROUPS}
    for group, ref_frames in REF_GROUPS.items():
        side = group.split("_")[0]
        sole = f"{side}_sole_link"
        for ref_frame in ref_frames:  # paired with lietraj's point nearest to it in the parent joint's frame
            rf = ref_model.frames[ref_model.getFrameId(ref_frame)]
            point = min(lt_groups[group], key=lambda p: np.linalg.norm(model.frames[robot.frame_id(p)].placement.translation - rf.placement.translation))
            lf = model.frames[robot.frame_id(point)]
            rel = lambda m, d, fid: (d.oMf[m.getFrameId(sole)].actInv(d.oMf[fid])).translation if group.endswith("foot") else None
            r_sole, l_sole = rel(ref_model, ref_data, ref_model.getFrameId(ref_frame)), rel(model, data, robot.frame_id(point))
            print(f"  {group}: reference {ref_frame} {fmt(rf.placement.translation)} (world at its stance {fmt(ref_data.oMf[ref_model.getFrameId(ref_frame)].translation)})"
                  + (f" sole-rel {fmt(r_sole)}" if r_sole is not None else ""))
            print(f"  {'':{len(group)}s}  lietraj   {point} {fmt(lf.placement.translation)} (world at its stance {fmt(data.oMf[robot.frame_id(point)].translation)})"
                  + (f" sole-rel {fmt(l_sole)}" if l_sole is not None else ""))
    # stance
    print("\nstance (the start pose; the target is it moved +1 m in x in both):")
    print(f"  base z: reference {q_ref[2]:.5f} m (robot.go_neutral()), lietraj {problem.start_q[2]:.5f} m (SRDF half_sitting)")
    for j in range(2, model.njoints):
        name = model.names[j]
        a = problem.start_q[model.joints[j].idx_q]
        if not ref_model.existJointName(name):
            print(f"  {name}: lietraj {a:+.5f}, reference (fixed link)")
            continue
        b = q_ref[ref_model.joints[ref_model.getJointId(name)].idx_q]
        if abs(a - b) > 1e-9:
            print(f"  {name}: lietraj {a:+.5f}, reference {b:+.5f}")
    for label, m, d, q, frames in (("reference", ref_model, ref_data, q_ref, [f for g in ("left_foot", "right_foot") for f in REF_GROUPS[g]]),
                                   ("lietraj", model, data, problem.start_q, [p for g in ("left_foot", "right_foot") for p in lt_groups[g]])):
        com = pin.centerOfMass(m, d, q)
        feet = np.array([d.oMf[m.getFrameId(f)].translation for f in frames])
        print(f"  {label}: CoM {fmt(com)}; foot corners x [{feet[:, 0].min():+.4f}, {feet[:, 0].max():+.4f}], z [{feet[:, 2].min():+.2e}, {feet[:, 2].max():+.2e}]; "
              f"CoM - support centre x {com[0] - feet[:, 0].mean():+.4f} m")


# ---------------------------------------------------------------------------------------------- (b) NLPs
#: the reference's row kinds -> lietraj's rows or bounds that state the same thing
KIND_MAP = {
    "dynamics": "dynamics", "q_integration": "base_integration + joint_integration", "v_integration": "velocity_integration",
    "friction": "friction", "force_z_nonnegative": "bound f_z >= 0", "force_norm": "force_norm", "kinematics": "kinematics",
    "force_rate": "force_rate (+ bound |f| <= D at lift-off)", "height": "bound c_z = 0", "no_slip": "no_slip (x, y only)",
    "clearance": "clearance", "time_total": "(none: fixed steps)",
}


def _none_to_inf(values, sign):
    return np.array([sign * np.inf if v is None else v for v in values], dtype=float)


def violation(g, lower, upper):
    return np.maximum(np.maximum(lower - g, g - upper), 0.0)


def node_list(nodes):
    nodes = sorted(set(nodes))
    return ",".join(map(str, nodes)) if len(nodes) <= 6 else f"{','.join(map(str, nodes[:3]))}..{nodes[-1]} ({len(nodes)})"


def compare_nlps(ref: dict) -> None:
    nlp = ref["nlp"]
    print("\n## (b) The NLPs at their warm starts (se3, the study's big-jump.toml against the reference's humanoid_jump.py)\n")
    contacts = ["stance" if c else "flight" for c in nlp["node_contacts"]]
    runs = [(k, len(list(g))) for k, g in __import__("itertools").groupby(contacts)]
    problem = load_problem(TASK, "se3")
    t = Transcription(problem)
    counts = [len(list(g)) for _, g in __import__("itertools").groupby(["stance" if len(p) else "flight" for p in
                                                                     [t.layout.force_idx[k] for k in range(problem.n_nodes)]])]
    print(f"nodes: reference K = {nlp['K']} = {' + '.join(f'{n} {k}' for k, n in runs)} (int(duration / h): int(0.3 / 0.05) = {int(0.3 / 0.05)}); "
          f"lietraj {problem.n_nodes} = {' + '.join(map(str, counts))} nodes (round(duration / h) = 20, 6, 20 intervals, the last node the last phase's)")
    lab = [s.split() for s in nlp["row_labels"]]
    clb, cub = _none_to_inf(nlp["clb"], -1), _none_to_inf(nlp["cub"], 1)
    g = np.array(nlp["g_fixed"])
    viol = violation(g, clb, cub)
    by_kind = collections.OrderedDict()
    for i, parts in enumerate(lab):
        by_kind.setdefault(parts[0], []).append(i)
    print("\nreference rows (at its x0, fixed variables at their bounds):")
    print(f"  {'kind':20s} {'rows':>5s}  {'bounds':24s} {'max viol.':>9s} {'rows viol.':>10s}  nodes violated   lietraj's counterpart")
    for kind, idx in by_kind.items():
        idx = np.array(idx)
        lo, hi = np.unique(clb[idx]), np.unique(cub[idx])
        bounds = f"[{lo[0]:g}, {hi[0]:g}]" if len(lo) == 1 and len(hi) == 1 else "+-effort (base rows 0)" if kind == "dynamics" else "mixed"
        bad = idx[viol[idx] > 1e-9]
        print(f"  {kind:20s} {len(idx):5d}  {bounds:24s} {viol[idx].max():9.3g} {len(bad):10d}  {node_list(int(lab[i][1]) for i in bad) or '-':15s}  {KIND_MAP.get(kind, '?')}")
    empty = _reference_empty_rows(ref)
    print(f"  rows the reference allocates but never writes (value 0, no Jacobian entries): {empty}")
    vlab = [s.split() for s in nlp["variable_labels"]]
    lb, ub, x0 = _none_to_inf(nlp["lb"], -1), _none_to_inf(nlp["ub"], 1), np.array(nlp["x0"])
    vkind = collections.OrderedDict()
    for i, parts in enumerate(vlab):
        vkind.setdefault(parts[0], []).append(i)
    print("reference variables: " + "; ".join(
        f"{k} {len(i)} ({int(np.sum(lb[i] == ub[i]))} fixed, {int(np.sum((np.isfinite(lb[i]) | np.isfinite(ub[i])) & (lb[i] != ub[i])))} bounded)"
        for k, i in ((k, np.array(v)) for k, v in vkind.items())))
    pos = np.array([i for i, parts in enumerate(vlab) if parts[0] == "position"])
    print(f"  warm start: contact positions all {fmt(np.unique(x0[pos]))} (the kinematics rows violated by the feet's positions), "
          f"last node's q the target (the last q_integration row off by 1 m), forces m g / n in each contact frame's local axes")

    z = initial_guess(t.layout)
    gl = t.constraints(z, np.zeros(t.n_constraints))
    vl = violation(gl, t.constraint_lower, t.constraint_upper)
    print("\nlietraj rows (at its warm start):")
    print(f"  {'kind':20s} {'rows':>5s}  {'bounds':24s} {'max viol.':>9s} {'rows viol.':>10s}  nodes violated")
    lk = collections.OrderedDict()
    for label in t.row_labels:
        lk.setdefault(label.kind, []).append(label)
    for kind, labels in lk.items():
        idx = np.concatenate([np.arange(L.start, L.stop) for L in labels])
        lo, hi = np.unique(t.constraint_lower[idx]), np.unique(t.constraint_upper[idx])
        bounds = f"[{lo[0]:g}, {hi[0]:.6g}]" if len(lo) == 1 and len(hi) == 1 else "+-effort (base rows 0)" if kind == "dynamics" else "mixed"
        bad = [L.node for L in labels if vl[L.start:L.stop].max() > 1e-9]
        print(f"  {kind:20s} {len(idx):5d}  {bounds:24s} {vl[idx].max():9.3g} {int(np.sum(vl[idx] > 1e-9)):10d}  {node_list(bad) or '-'}")
    low, high = t.variable_bounds()
    outside = violation(z, low, high)
    lay = t.layout
    print(f"lietraj variables: {t.n_variables} ({int(np.sum(low == high))} fixed: joints and v at the first and last node, a at the last, "
          f"every c_z); {int(np.sum(outside > 0))} warm-start entries outside their bounds, by up to {outside.max():.4g} "
          f"(the lift-off forces, nodes {node_list(lay.pair_node[np.isin(lay.force_cols[:, 2], np.flatnonzero(outside > 0))])}: "
          f"m g / 8 = {problem.weight / 8:.2f} N against the +-{problem.force_rate:g} N bound; Ipopt moves them inside before its first iteration)")
    # the dynamics rows' violation: same physics, different stance
    for label, gv, lo_, hi_, rows in (("reference", g, clb, cub, [i for i, p in enumerate(lab) if p[0] == "dynamics"]),
                                       ("lietraj", gl, t.constraint_lower, t.constraint_upper,
                                        np.concatenate([np.arange(L.start, L.stop) for L in lk["dynamics"]]))):
        rows = np.asarray(rows)
        nv = 36 if label == "reference" else problem.robot.model.nv
        per_node = gv[rows].reshape(-1, nv)
        v = violation(gv[rows], lo_[rows], hi_[rows]).reshape(-1, nv)
        stance_node = per_node[0]
        print(f"  dynamics at node 0 ({label}): base wrench residual {fmt(stance_node[:6], 2)}; joints over their effort: "
              f"{int(np.sum(v[0, 6:] > 1e-9))}; a flight node's base residual {fmt(per_node[[i for i, c in enumerate(contacts) if c == 'flight'][0] if label == 'reference' else counts[0]][:6], 1)}")


def _reference_empty_rows(ref: dict) -> str:
    nlp = ref["nlp"]
    contacts = nlp["node_contacts"]
    K = nlp["K"]
    slip = sum(3 * len(contacts[k]) for k in range(K) if contacts[k] and (k == K - 1 or not contacts[k + 1]))
    friction = 6 * (len(contacts[-1]) - 1)
    rate = 3 * len(contacts[-1])
    return (f"{slip} no_slip rows (= 0) at the nodes before a flight and at the last node; {friction} friction rows (>= 0) at the last "
            f"node (only its first frame's are written); {rate} force_rate rows at the last node")


# ---------------------------------------------------------------------------------------------- (c) swaps
class LiftOffRows(Constraint):
    """The reference's lift-off force rate as rows, f_{k+1} - f_k with f_{k+1} = 0: -f_k in [-D, D] (3 rows per point
    lifting off), instead of lietraj's variable bounds."""

    name = "force_rate_liftoff"

    @classmethod
    def leaving(cls, layout):
        last = layout.n_nodes - 1
        return np.flatnonzero(leaving_pairs(layout) & ~free_intervals(layout)[np.minimum(layout.pair_node, last - 1)])

    @classmethod
    def layout_rows(cls, layout):
        pairs = cls.leaving(layout)
        rate = layout.problem.force_rate_bounds[layout.pair_node[pairs], None]
        return Rows(layout.pair_node[pairs], 3, -rate, rate, point=layout.pair_point[pairs], place="interval_point")

    def __init__(self, layout, rows, pattern):
        super().__init__(layout, rows, pattern)
        self.cols = layout.force_cols[self.leaving(layout)]
        add_diagonal(pattern, rows, self.cols, -1.0)

    def value(self, ws, z, out):
        out[self.rows] = -z[self.cols]


class Swapped(Transcription):
    """lietraj's transcription with row/bound swaps: ``liftoff_rows`` (the lift-off force rate as rows, not bounds),
    ``base_bounds`` (the first and last node's base fixed by variable bounds, no start/target rows)."""

    def __init__(self, problem, liftoff_rows=False, base_bounds=False):
        kinds = [k for k in KINDS if not (base_bounds and k is Boundaries)] + ([LiftOffRows] if liftoff_rows else [])
        self.liftoff_rows, self.base_bounds = liftoff_rows, base_bounds
        super().__init__(problem, kinds=tuple(kinds))

    def variable_bounds(self):
        low, high = super().variable_bounds()
        lay, problem = self.layout, self.problem
        if self.liftoff_rows:
            cols = lay.force_cols[LiftOffRows.leaving(lay)]
            low[cols], high[cols] = -np.inf, np.inf
            low[cols[:, 2]] = 0.0
        if self.base_bounds:
            for k, q in ((0, problem.start_q), (lay.n_nodes - 1, problem.target_q)):
                low[lay.base_idx[k]] = high[lay.base_idx[k]] = lay.rep.from_pose(pin.XYZQUATToSE3(q[:7]))
        return low, high


def reference_warm_start(t, z, target_last=False, positions_zero=False):
    """lietraj's warm start with the reference's: the last node at the target pose; the contact positions at 0."""
    lay, problem = t.layout, t.problem
    if target_last:
        last = lay.n_nodes - 1
        z[lay.base_idx[last]] = lay.rep.from_pose(pin.XYZQUATToSE3(problem.target_q[:7]))
        z[lay.joint_idx[last]] = problem.target_q[7:]
    if positions_zero:
        z[lay.pos_cols] = 0.0
    return z


def task_text(nodes=False, robot=None) -> str:
    """big-jump.toml with the reference's node counts (durations 1.0, 0.25, 0.95: 20, 5, 20 nodes) and/or a [robot] table."""
    text = TASK.read_text()
    if nodes:
        durations = iter(["1.0", "0.25", "0.95"])
        text = re.sub(r"^duration = [0-9.]+$", lambda m: f"duration = {next(durations)}", text, flags=re.M)
    if robot is not None:
        text = text.replace('robot = "talos"\n', "") + "\n" + robot
    return text


def _inline(points):
    return "[" + ", ".join("{ " + ", ".join(f'{k} = {json.dumps(v)}' for k, v in p.items()) + " }" for p in points) + "]"


def robot_table(kind: str, ref: dict) -> str:
    """A [robot] table: ``reference`` (its URDF, its go_neutral stance, its contact frames), ``locked_grippers``
    (example-robot-data's, half_sitting, the gripper joints locked as well), ``reference_stance``
    (example-robot-data's with the reference's start pose)."""
    base = load_problem(TASK, "se3").robot
    if kind == "reference":
        stance = ref["stance"]["start_q"]
        contacts = {g: [{"frame": f"ref_{f}", "parent": f} for f in frames] for g, frames in REF_GROUPS.items()}
        head = f'urdf = "{REF_URDF}"\nname = "talos_reference"\npackage_dir = "{REF_TALOS}"\n'
    else:
        urdf = robots_directory() / "talos_data/robots/talos_full_v2.urdf"
        model = base.model
        locked = list(base.locked_joints) + (["gripper_left_joint", "gripper_right_joint"] if kind == "locked_grippers" else [])
        q = load_problem(TASK, "se3").start_q.copy()
        if kind == "reference_stance":
            ref_model = urdf_model(REF_URDF)
            q_ref = np.array(ref["stance"]["start_q"])
            q[:7] = q_ref[:7]
            for j in range(2, model.njoints):
                if ref_model.existJointName(model.names[j]):
                    q[model.joints[j].idx_q] = q_ref[ref_model.joints[ref_model.getJointId(model.names[j])].idx_q]
            stance = q.tolist()
        else:  # drop the two gripper joints from half_sitting
            keep = [i for i in range(7)] + [model.joints[j].idx_q for j in range(2, model.njoints)
                                             if model.names[j] not in ("gripper_left_joint", "gripper_right_joint")]
            stance = q[keep].tolist()
        contacts = {g: [{"frame": f"my_{p}", "parent": model.frames[model.frames[base.frame_id(p)].parentFrame].name,
                         "offset": model.frames[base.frame_id(p)].placement.translation.tolist()} for p in base.contact_groups[g]]
                    for g in REF_GROUPS}
        # the offsets after lietraj's snap to the ground differ by 0.1 mm from the corners; use the unsnapped corners
        for g in ("left_foot", "right_foot"):
            for p in contacts[g]:
                p["offset"] = [p["offset"][0], p["offset"][1], -0.107]
        head = f'urdf = "{urdf}"\nname = "talos_{kind}"\npackage_dir = "{robots_directory().parent.parent}"\nlocked_joints = {json.dumps(locked)}\n'
    lines = ["[robot]", head.rstrip(), f"stance = {json.dumps([float(v) for v in stance])}", 'ground_groups = ["left_foot", "right_foot"]',
             "", "[robot.contacts]"] + [f"{g} = {_inline(p)}" for g, p in contacts.items()]
    return "\n".join(lines) + "\n"


def run_swap(path: Path, *, liftoff_rows=False, base_bounds=False, target_last=False, positions_zero=False):
    problem = load_problem(path, "se3")
    t = Swapped(problem, liftoff_rows=liftoff_rows, base_bounds=base_bounds)
    z = reference_warm_start(t, initial_guess(t.layout), target_last=target_last, positions_zero=positions_zero)
    started = time.perf_counter()
    result = solve(problem, z, transcription=t, verify=False, defaults=STUDY_OPTIONS, stop="converged")
    return result, time.perf_counter() - started, problem.n_nodes, t.n_variables, t.n_constraints


SWAPS = [
    # name, task variant (nodes, robot kind), transcription/warm-start options
    ("lietraj's big jump (Table III)", dict(), dict()),
    ("node counts 20/5/20 (durations 1.0, 0.25, 0.95)", dict(nodes=True), dict()),
    ("reference URDF, its stance and contact frames ([robot] table)", dict(robot="reference"), dict()),
    ("  example-robot-data's, gripper joints locked (nv 36)", dict(robot="locked_grippers"), dict()),
    ("  example-robot-data's with the reference's stance", dict(robot="reference_stance"), dict()),
    ("warm start: last node at the target", dict(), dict(target_last=True)),
    ("warm start: contact positions at 0", dict(), dict(positions_zero=True)),
    ("lift-off force rate as rows, not bounds", dict(), dict(liftoff_rows=True)),
    ("start/target base as fixed variables, not rows", dict(), dict(base_bounds=True)),
]


def combos():
    everything = dict(liftoff_rows=True, base_bounds=True, target_last=True, positions_zero=True)
    return [
        ("all of the above (reference URDF, nodes, warm start, rows)", dict(nodes=True, robot="reference"), everything),
        ("  all but the node counts", dict(robot="reference"), everything),
        ("  all but the reference URDF", dict(nodes=True), everything),
        ("  all but the warm start", dict(nodes=True, robot="reference"), dict(liftoff_rows=True, base_bounds=True)),
        ("  all but the lift-off rows", dict(nodes=True, robot="reference"), dict(base_bounds=True, target_last=True, positions_zero=True)),
        ("  all but the base bounds", dict(nodes=True, robot="reference"), dict(liftoff_rows=True, target_last=True, positions_zero=True)),
        ("node counts + lift-off rows only", dict(nodes=True), dict(liftoff_rows=True)),
        ("node counts + lift-off rows + reference URDF", dict(nodes=True, robot="reference"), dict(liftoff_rows=True)),
    ]


def swaps(ref: dict, workdir: Path, which: list[int] | None) -> None:
    workdir.mkdir(parents=True, exist_ok=True)
    print("\n## (c) Swaps: se3 under STUDY_OPTIONS (solve(problem, warm start, transcription, defaults=STUDY_OPTIONS))\n")
    print(f"the reference's own run of its humanoid_jump.py: {ref['solve'].get('iterations', '?')} iterations, status {ref['solve'].get('status', '?')}\n")
    print("| change | nodes | variables | rows | iterations | converged | task done | wall s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for i, (name, variant, options) in enumerate(SWAPS + combos()):
        if which is not None and i not in which:
            continue
        robot = robot_table(variant["robot"], ref) if variant.get("robot") else None
        path = workdir / f"big-jump-swap{i}.toml"
        path.write_text(task_text(nodes=variant.get("nodes", False), robot=robot))
        result, wall, n_nodes, nvar, ncon = run_swap(path, **options)
        print(f"| {name} | {n_nodes} | {nvar} | {ncon} | {result.iterations} | {'yes' if result.converged else 'no'} | "
              f"{'yes' if result.task_done else 'no'} | {wall:.1f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference-json", type=Path, default=Path("/tmp/bigjump/reference.json"))
    parser.add_argument("--workdir", type=Path, default=Path("/tmp/bigjump/variants"))
    parser.add_argument("--swaps", action="store_true", help="solve the swaps (one solve at a time, about 10 s each)")
    parser.add_argument("--only", type=int, nargs="*", default=None, help="only these swaps (indices in the table's order)")
    parser.add_argument("--no-compare", action="store_true", help="skip (a) and (b)")
    args = parser.parse_args()
    ref = json.loads(args.reference_json.read_text())
    if not args.no_compare:
        compare_models(ref)
        compare_nlps(ref)
    if args.swaps:
        swaps(ref, args.workdir, args.only)


if __name__ == "__main__":
    main()
