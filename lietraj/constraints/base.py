"""What a constraint kind is: its rows, its Jacobian blocks, its value and its Jacobian fill.

A kind (one module of this package, registered in ``KINDS`` of its
``__init__``) is a :class:`Constraint` subclass, in the spirit of an ifopt
constraint set or a crocoddyl residual:

* ``layout_rows(layout)`` (a classmethod) declares its row instances, their bounds,
  labels and places (:class:`~lietraj.layout.Rows`); the layout numbers them.
* ``__init__(layout, rows, pattern)`` declares its blocks' true sparsity once
  on the :class:`~lietraj.assembly.SparsePattern`, constant blocks with their
  values (written once); ``rows`` is (instances, size), its global rows.
* ``value(ws, z, out)`` writes its rows of the constraint vector at z, and
  ``jacobian(ws, z, data)`` its non-constant entries, both for all nodes at
  once, reading the :class:`~lietraj.workspace.Workspace`'s passes (the state,
  ``tau``, the tangent maps, the point Jacobians), which the transcription has
  run before. ``jacobian_chunk`` receives the RNEA derivatives a run of nodes
  at a time (only the dynamics needs them).

``section`` names the part of a callback its time is counted in by the
profiler (:mod:`lietraj.profile`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..assembly import Gather, SparsePattern
from ..layout import Layout, Rows
from ..phases import node_steps
from ..workspace import Workspace


class Constraint:
    """One kind of constraint rows (see the module docstring)."""

    name: ClassVar[str]
    #: the label kinds its rows carry (default: its name)
    labels: ClassVar[tuple[str, ...]] = ()
    section: ClassVar[str] = "contacts"

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        self.layout = layout
        self.rows = rows

    @classmethod
    def layout_rows(cls, layout: Layout) -> Rows:
        """Its row instances (numbered by the layout into ``rows``)."""
        raise NotImplementedError

    @classmethod
    def label_kinds(cls) -> tuple[str, ...]:
        """The kinds its row labels carry."""
        return cls.labels or (cls.name,)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        """Write its rows of the constraint vector at z into ``out`` (m,)."""
        raise NotImplementedError

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        """Write the non-constant entries (none by default: every block constant)."""

    jacobian_chunk: Callable[[Workspace, np.ndarray, int, int], None] | None = None


def no_rows(size: int) -> Rows:
    """No instances: the rows of a kind that does not apply to the problem."""
    return Rows(np.zeros(0, dtype=int), size, 0.0, 0.0)


def pair_rows(layout: Layout, size: int, lower: ArrayLike, upper: ArrayLike) -> Rows:
    """``size`` rows per contact pair (node, point in contact), placed with the node's points."""
    return Rows(layout.pair_node, size, lower, upper, point=layout.pair_point, place="point")


def interval_rows(layout: Layout, size: int) -> Rows:
    """``size`` equality rows per interval k = 0 .. N - 1, placed after node k's points."""
    return Rows(np.arange(layout.n_nodes - 1), size, 0.0, 0.0, place="interval")


def stay_rows(layout: Layout, size: int, lower: ArrayLike, upper: ArrayLike, stays: np.ndarray | None = None) -> Rows:
    """``size`` rows per point in contact at k and k + 1 (of ``stays``, indices into the layout's
    stays; default all), placed after interval k's rows."""
    first = layout.stay_from if stays is None else layout.stay_from[stays]
    return Rows(layout.pair_node[first], size, lower, upper, point=layout.pair_point[first], place="interval_point")


class StepColumns:
    """The blocks of a kind's rows against the free steps (:attr:`Layout.step_idx`, one per interval of a
    phase whose duration is a decision): instance i's rows depend on step c where ``depends[i, c]``,
    through one quantity of the instance (a step, a weight); :meth:`write` takes the rows' derivatives
    by it and its derivatives by the steps."""

    def __init__(self, pattern: SparsePattern, layout: Layout, rows: np.ndarray, depends: np.ndarray):
        self.instance, self.duration = np.nonzero(depends)
        self.block = pattern.add(rows[self.instance], layout.step_idx[self.duration][:, None]) if len(self.instance) else None

    def write(self, data: np.ndarray, row_derivative: np.ndarray, sensitivity: np.ndarray) -> None:
        """``row_derivative`` (instances, size): d rows / d quantity; ``sensitivity`` (instances, free
        steps): d quantity / d h_c."""
        if self.block is not None:
            scale = sensitivity[self.instance, self.duration]
            self.block.write(data, (row_derivative[self.instance] * scale[:, None])[:, :, None])


class LinearDifference(Constraint):
    """Rows z[later] - z[earlier] (- h w) between nodes, with constant diagonal blocks: ``columns(layout)``
    gives (later, earlier, rates), (instances, size) columns each, ``rates`` a tuple (empty: no rate
    term) whose mean is the rate w (one: Euler's rate; two: the trapezoid's ends); ``terms`` their values
    at z (later, earlier, w or None); ``steps(steps, node_steps)`` each instance's h from the intervals'
    steps and the nodes' (the problem's, or the workspace's at z). Where the steps are decisions the
    rate blocks are written at each state, with the columns of the durations."""

    @classmethod
    def columns(cls, layout: Layout) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        raise NotImplementedError

    def steps(self, steps: np.ndarray, node_steps: np.ndarray) -> np.ndarray:
        """(instances, ...) each instance's step h of its rate term from the intervals' ``steps`` and the
        nodes' ``node_steps`` (by default its interval's)."""
        return steps

    def terms(self, ws: Workspace, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """z at the columns of :meth:`columns`, the rates' mean."""
        return z[self.later], z[self.earlier], mean([z[rate] for rate in self.rates]) if self.rates else None

    def __init__(self, layout: Layout, rows: np.ndarray, pattern: SparsePattern):
        super().__init__(layout, rows, pattern)
        self.later, self.earlier, self.rates = self.columns(layout)
        add_diagonal(pattern, rows, self.later, 1.0)
        add_diagonal(pattern, rows, self.earlier, -1.0)
        self.free = bool(self.rates) and len(layout.step_idx) > 0
        if self.rates:
            problem, self.share = layout.problem, 1.0 / len(self.rates)  # each rate's part of the mean
            self.h = self.steps(problem.steps, problem.node_steps)[:, None]
            if self.free:
                self.rate_blocks = [pattern.add(rows, rate, np.eye(rows.shape[1], dtype=bool)) for rate in self.rates]
                self.sensitivity = self.steps(problem.step_sensitivity, node_steps(problem.step_sensitivity))
                self.durations = StepColumns(pattern, layout, rows, self.sensitivity != 0)
            else:
                for rate in self.rates:
                    add_diagonal(pattern, rows, rate, -self.h[:, 0] * self.share)

    def value(self, ws: Workspace, z: np.ndarray, out: np.ndarray) -> None:
        later, earlier, rate = self.terms(ws, z)
        if rate is None:
            out[self.rows] = later - earlier
        else:
            out[self.rows] = later - earlier - (self.steps(ws.steps, ws.node_steps)[:, None] if self.free else self.h) * rate

    def jacobian(self, ws: Workspace, z: np.ndarray, data: np.ndarray) -> None:
        if not self.free:
            return
        h = self.steps(ws.steps, ws.node_steps)
        for block, rate in zip(self.rate_blocks, self.rates):  # the diagonals' entries
            block.write(data, -np.broadcast_to(h[:, None] * self.share, rate.shape))
        self.durations.write(data, -self.terms(ws, z)[2], self.sensitivity)


def mean(parts: list[np.ndarray]) -> np.ndarray:
    """The mean of equal-shaped arrays (one: itself, the same array)."""
    return parts[0] if len(parts) == 1 else sum(parts[1:], parts[0]) / len(parts)


def add_diagonal(pattern: SparsePattern, rows: np.ndarray, cols: np.ndarray, scale: float | np.ndarray) -> None:
    """A constant block ``scale`` I (diagonal pattern) of each instance's rows against its cols (``scale``:
    one number, or one per instance)."""
    size = rows.shape[1]
    pattern.add(rows, cols, np.eye(size, dtype=bool), np.multiply.outer(scale, np.eye(size)))


def directional_rows(points: np.ndarray, directions: np.ndarray, world_jac: np.ndarray) -> np.ndarray:
    """(m, d, nv) the rows w . J_lin of points (m, 3) along directions (m, d, 3), from their joints' world-frame
    Jacobians (m, 6, nv) (Pinocchio's data.J): a point's linear Jacobian is J_v - [p]x J_w, so w . J_lin = [w, p x w] . J."""
    lever = np.concatenate([directions, np.cross(points[:, None, :], directions)], axis=2)
    return lever @ world_jac


def per_joint_gather(pattern: SparsePattern, layout: Layout, slot_of: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                     mask_of_support: Callable[[np.ndarray], np.ndarray], source_shape: tuple[int, int],
                     offset: tuple[int, int] = (0, 0), transposed: bool = False, items: np.ndarray | None = None) -> Gather | None:
    """One block per joint that carries points (its points share its support pattern), over the pairs or
    free points (``slot_of`` gives each one's joint slot) that it holds; all of them read with one gather
    from a source (``items`` indexes it; default the pairs or free points themselves). None if empty."""
    parts = []
    for slot, support in enumerate(layout.slot_support):
        chosen = np.flatnonzero(slot_of == slot)
        if chosen.size:
            block = pattern.add(rows[chosen], cols[chosen], mask_of_support(support))
            parts.append(block.gather(chosen if items is None else items[chosen], source_shape, offset, transposed))
    return Gather.join(parts) if parts else None
