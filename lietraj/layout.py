"""The frozen layout of one problem's transcription: where each variable and each constraint row is.

Decision vector, node after node (k = 0..N)::

    [ x_k (nx: base, the representation's coordinates) | s_k (nj: joint positions)
      | v_k (nv) | a_k (nv) | per contact point in contact at k: f (3, world) , c (3, world) ]

then, after the last node, the steps of the intervals of the phases whose duration is a decision
(one each: each row reads its own interval's, so the KKT system stays banded; rows hold a phase's
steps equal).

Constraint vector: the rows of every constraint kind (``lietraj/constraints/``),
each kind's instances placed by (node, place, point, registry order) with the
places of :data:`PLACES`::

    start (the start boundary), then per node k:
      node            dynamics
      point           per point, in point order: kinematics, friction, force bound; or clearance
      interval        (k < N) velocity, base and joint integration, torque rate
      interval_point  (k < N) per point in contact at k and k + 1: no slip, force rate
    end (the target boundary)

A :class:`Layout` holds index arrays only (no evaluation state); its arrays are
read-only and its attributes cannot be reassigned. The workspace
(:mod:`lietraj.workspace`) holds what evaluations write.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .problem import Problem
from .representations.lie import skew

#: Where a kind's rows go within its node's rows (see the module docstring), in order.
PLACES = ("start", "node", "point", "interval", "interval_point", "end")


@dataclass(frozen=True)
class RowLabel:
    """Rows ``start:stop`` of the constraint vector hold ``kind`` at ``node`` (for ``point``, if any)."""

    kind: str
    node: int
    point: str | None
    start: int
    stop: int


@dataclass(frozen=True)
class Rows:
    """A kind's row instances: instance i is ``size`` rows at ``node[i]`` (for point ``point[i]``, -1 for
    none) with bounds ``lower``, ``upper`` (broadcast to (count, size)); ``place`` and ``label`` are one
    of :data:`PLACES` and the label's kind, for all instances or one each."""

    node: np.ndarray
    size: int
    lower: ArrayLike
    upper: ArrayLike
    point: np.ndarray | None = None
    place: str | Sequence[str] = "node"
    label: str | Sequence[str] | None = None


class RowKind(Protocol):
    """What the layout needs of a constraint kind: its name and its rows."""

    name: str

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows: ...


def tree_pattern(model: pin.Model) -> np.ndarray:
    """(nv, nv) bool: dofs i, j share a branch (one joint supports the other) — RNEA's derivative pattern."""
    joint_of_dof = np.empty(model.nv, dtype=int)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        joint_of_dof[joint.idx_v : joint.idx_v + joint.nv] = joint_id
    related = np.zeros((model.njoints, model.njoints), dtype=bool)
    for j in range(model.njoints):
        for ancestor in model.supports[j]:
            related[j, ancestor] = related[ancestor, j] = True
    return related[np.ix_(joint_of_dof, joint_of_dof)]


def support_dofs(model: pin.Model, joint_id: int) -> np.ndarray:
    """(nv,) bool: dofs of the joints that move ``joint_id`` (its support)."""
    mask = np.zeros(model.nv, dtype=bool)
    for j in model.supports[joint_id]:
        if j > 0:
            joint = model.joints[j]
            mask[joint.idx_v : joint.idx_v + joint.nv] = True
    return mask


class Layout:
    """Variable and row layout of one problem (read-only once built).

    Variables: ``base_idx`` (N+1, nx), ``joint_idx`` (N+1, nj), ``vel_idx`` and ``acc_idx``
    (N+1, nv), ``step_idx`` (free intervals,); the contact pairs (node, point) in contact, in layout order (``pair_node``,
    ``pair_point``), with ``force_cols`` and ``pos_cols`` (pairs, 3); ``force_idx[k][j]`` and
    ``pos_idx[k][j]`` give the same per node and point. ``free_node``, ``free_point``: the
    (node, point) not in contact; ``stay_from``, ``stay_to``: the pairs of a point in contact
    at k and k + 1; of those, ``slip_stays`` get no-slip rows and ``turn_stays`` a turn row along
    ``turn_direction`` (stays, 2), and ``height_implied`` (pairs,) marks the points whose height the
    others' imply (:meth:`_contact_roles`). Rows: ``rows[kind]`` (instances, size) per kind of ``kinds``,
    ``row_labels`` in row order, ``constraint_lower``, ``constraint_upper`` (m,).
    """

    def __init__(self, problem: Problem, kinds: Sequence[type[RowKind]]):
        self.problem = problem
        self.model = model = problem.robot.model
        self.rep = problem.representation
        self.nx, self.nv, self.nj = self.rep.nx, model.nv, model.nv - 6
        self.n_nodes = problem.n_nodes
        self.points = problem.points
        self.n_contact_points = len(problem.robot.contact_points)
        self.frame_ids = [problem.robot.frame_id(p) for p in self.points]
        self.frame_joint = np.array([model.frames[f].parentJoint for f in self.frame_ids])
        self.frame_offset = np.array([model.frames[f].placement.translation for f in self.frame_ids])
        self.active = problem.in_contact()
        self.tree = tree_pattern(model)
        self._layout_variables()
        self._contact_roles()
        self._group_wrenches()
        self._layout_rows(kinds)
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        self._frozen = True

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(f"a Layout is frozen: cannot set {name!r}")
        super().__setattr__(name, value)

    def _layout_variables(self) -> None:
        n, nx, nj, nv = self.n_nodes, self.nx, self.nj, self.nv
        base, joint, vel, acc, force, position, pair_node, pair_point = [], [], [], [], [], [], [], []
        offset = 0
        for k in range(n):
            for store, size in ((base, nx), (joint, nj), (vel, nv), (acc, nv)):
                store.append(np.arange(offset, offset + size))
                offset += size
            for j in np.flatnonzero(self.active[k]):
                force.append(np.arange(offset, offset + 3))
                position.append(np.arange(offset + 3, offset + 6))
                pair_node.append(k)
                pair_point.append(j)
                offset += 6
        self.step_idx = np.arange(offset, offset + len(self.problem.free_intervals))
        self.n_variables = offset + len(self.step_idx)
        self.base_idx, self.joint_idx = np.array(base), np.array(joint)
        self.vel_idx, self.acc_idx = np.array(vel), np.array(acc)
        self.force_cols = np.array(force, dtype=int).reshape(-1, 3)
        self.pos_cols = np.array(position, dtype=int).reshape(-1, 3)
        self.pair_node = np.array(pair_node, dtype=int)
        self.pair_point = np.array(pair_point, dtype=int)
        self.pair_of = {(k, j): i for i, (k, j) in enumerate(zip(pair_node, pair_point))}
        self.force_idx = [{} for _ in range(n)]
        self.pos_idx = [{} for _ in range(n)]
        for i, (k, j) in enumerate(zip(pair_node, pair_point)):
            self.force_idx[k][j] = self.force_cols[i]
            self.pos_idx[k][j] = self.pos_cols[i]
        free = np.argwhere(~self.active)
        self.free_node, self.free_point = free[:, 0], free[:, 1]
        stays = [(self.pair_of[(k, j)], self.pair_of[(k + 1, j)]) for k, j in zip(pair_node, pair_point) if (k + 1, j) in self.pair_of]
        self.stay_from = np.array([a for a, _ in stays], dtype=int)
        self.stay_to = np.array([b for _, b in stays], dtype=int)

    def _contact_roles(self) -> None:
        """Which contact rows each point in contact gets (:data:`~lietraj.problem.CONTACT_ROW_FORMS`). Under
        ``independent``, in a group of points on one joint: the first point (A) keeps its no-slip
        rows; the point farthest from it (B) gets one turn row instead, its move along the horizontal
        normal to A-B at the start pose; the others follow. A is on the ground with B (2 heights) and,
        if the points span a plane, with the point farthest from line A-B (3); the rest's heights
        follow. The roles go to the group's points that are down: at each node for the heights, at both
        ends of an interval for its stays (a flip's lead keeps part of a foot down). Under ``all`` every
        point keeps every row."""
        problem, stays = self.problem, len(self.stay_from)
        slip = np.ones(stays, dtype=bool)
        turn = np.zeros(stays, dtype=bool)
        direction = np.zeros((stays, 2))
        implied = np.zeros(len(self.pair_node), dtype=bool)
        if problem.contact_rows == "independent":
            data = self.model.createData()
            pin.framesForwardKinematics(self.model, data, problem.start_q)
            stay_node, stay_point = self.pair_node[self.stay_from], self.pair_point[self.stay_from]
            for names in problem.robot.contact_groups.values():
                members = [self.points.index(name) for name in names]
                if len(members) < 2 or len(set(self.frame_joint[members])) > 1:
                    continue
                for k in range(self.n_nodes):
                    down = [j for j in members if self.active[k, j]]
                    roles = self._rigid_roles(down, data)
                    if roles is not None:
                        held = {down[i] for i in roles[2]}
                        implied[(self.pair_node == k) & np.isin(self.pair_point, [j for j in down if j not in held])] = True
                    staying = [j for j in down if k + 1 < self.n_nodes and self.active[k + 1, j]]
                    roles = self._rigid_roles(staying, data)
                    if roles is None:
                        continue
                    for i, j in enumerate(staying):
                        at = (stay_node == k) & (stay_point == j)
                        slip[at], turn[at], direction[at] = i == 0, i == roles[0], roles[1]
        self.slip_stays, self.turn_stays = np.flatnonzero(slip), np.flatnonzero(turn)
        self.turn_direction = direction[self.turn_stays]
        self.height_implied = implied

    def _rigid_roles(self, group: list[int], data) -> tuple[int, np.ndarray, set[int]] | None:
        """For points ``group`` (indices, one joint's, at the start pose in ``data``), A the first: B's place in
        it, the unit horizontal normal to A-B and the places whose heights are held; None for fewer than two
        points or B above A (no horizontal line to turn about)."""
        if len(group) < 2:
            return None
        offsets = self.frame_offset[group] - self.frame_offset[group[0]]
        far = int(np.argmax(np.linalg.norm(offsets, axis=1)))
        across = offsets - np.outer(offsets @ offsets[far], offsets[far]) / (offsets[far] @ offsets[far])
        third = int(np.argmax(np.linalg.norm(across, axis=1)))
        held = {0, far} | ({third} if np.linalg.norm(across[third]) > 1e-6 else set())
        line = np.subtract(*(data.oMf[self.frame_ids[group[i]]].translation[:2] for i in (far, 0)))
        if np.linalg.norm(line) < 1e-6:
            return None
        return far, np.array([-line[1], line[0]]) / np.linalg.norm(line), held

    def _group_wrenches(self) -> None:
        """The joints that carry contact points (their placements and Jacobians give every point's), and
        the grouping of the contact forces into one wrench per (node, joint)."""
        n, model = self.n_nodes, self.model
        self.point_joints = sorted({int(j) for j in self.frame_joint})
        self.point_slot = np.array([self.point_joints.index(j) for j in self.frame_joint], dtype=int)
        self.pair_slot = self.point_slot[self.pair_point]
        self.slot_support = np.array([support_dofs(model, joint) for joint in self.point_joints])  # (slots, nv) bool
        self.force_slots = [(slot, joint) for slot, joint in enumerate(self.point_joints) if slot in set(self.pair_slot)]
        self.force_slot_index = np.array([slot for slot, _ in self.force_slots], dtype=int)
        self.pair_force_slot = np.searchsorted(self.force_slot_index, self.pair_slot)  # each pair's joint among those
        # per node, the force joints whose wrench to set: loaded now or at the node before (to clear it)
        loaded = np.zeros((n, len(self.force_slots)), dtype=bool)
        loaded[self.pair_node, self.pair_force_slot] = True
        self.wrench_updates = [np.flatnonzero(now | before).tolist() for now, before in zip(loaded, np.roll(loaded, 1, axis=0))]
        # pairs grouped by (node, force joint): a joint's wrench is the sum over its group, one reduceat
        self.wrench_order = np.lexsort((self.pair_force_slot, self.pair_node))
        group_key = (self.pair_node * len(self.force_slots) + self.pair_force_slot)[self.wrench_order]
        self.wrench_starts = np.flatnonzero(np.diff(group_key, prepend=-1))
        self.wrench_node = self.pair_node[self.wrench_order][self.wrench_starts]
        self.wrench_slot = self.pair_force_slot[self.wrench_order][self.wrench_starts]
        self.loaded_nodes = np.unique(self.pair_node)  # the nodes with a contact force (the others need no wrench terms)
        self.wrench_loaded_node = np.searchsorted(self.loaded_nodes, self.wrench_node)
        # a pair's joint-local wrench (f, r x f) = lever @ f for its offset r in the joint frame
        offsets = self.frame_offset[self.pair_point]
        self.pair_lever = np.concatenate([np.broadcast_to(np.eye(3), (len(offsets), 3, 3)), skew(offsets)], axis=1)

    def _layout_rows(self, kinds: Sequence[type[RowKind]]) -> None:
        """Every kind's instances sorted by (node, place, point, registry order), then numbered."""
        specs = [kind.layout_rows(self) for kind in kinds]
        instances = []  # (node key, place, point, kind, instance)
        for index, (kind, spec) in enumerate(zip(kinds, specs)):
            count = len(spec.node)
            places = [spec.place] * count if isinstance(spec.place, str) else list(spec.place)
            points = np.full(count, -1) if spec.point is None else spec.point
            for i, (node, place, point) in enumerate(zip(spec.node, places, points)):
                rank = PLACES.index(place)
                key = -1 if place == "start" else self.n_nodes if place == "end" else int(node)
                instances.append((key, rank, int(point), index, i))
        instances.sort()
        starts = [np.zeros((len(spec.node),), dtype=int) for spec in specs]
        labels, lower, upper, count = [], [], [], 0
        bounds = [(np.broadcast_to(np.asarray(s.lower, float), (len(s.node), s.size)),
                   np.broadcast_to(np.asarray(s.upper, float), (len(s.node), s.size))) for s in specs]
        for _, _, point, index, i in instances:
            spec, kind = specs[index], kinds[index]
            label = kind.name if spec.label is None else spec.label if isinstance(spec.label, str) else spec.label[i]
            labels.append(RowLabel(label, int(spec.node[i]), None if point < 0 else self.points[point], count, count + spec.size))
            lower.append(bounds[index][0][i])
            upper.append(bounds[index][1][i])
            starts[index][i] = count
            count += spec.size
        self.rows = {kind.name: (start[:, None] + np.arange(spec.size)).reshape(-1, spec.size)
                     for kind, spec, start in zip(kinds, specs, starts)}
        self.n_constraints = count
        self.row_labels = tuple(labels)
        self.row_starts = np.array([label.start for label in labels], dtype=int)
        self.constraint_lower = np.concatenate(lower) if lower else np.zeros(0)
        self.constraint_upper = np.concatenate(upper) if upper else np.zeros(0)

    # ------------------------------------------------------------------ inspection
    def rows_of(self, kind: str, node: int | None = None) -> list[RowLabel]:
        """Labels of the rows of one constraint kind (optionally at one node)."""
        return [label for label in self.row_labels if label.kind == kind and (node is None or label.node == node)]

    def label_of_row(self, row: int) -> RowLabel:
        """The label holding constraint row ``row``."""
        if not 0 <= row < self.n_constraints:
            raise IndexError(f"no constraint row {row}")
        return self.row_labels[int(np.searchsorted(self.row_starts, row, side="right")) - 1]
