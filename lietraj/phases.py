"""The time grid of a problem: phases, their steps, durations that are decisions, and the node weights.

A :class:`Phase` lasts a duration (or a range: :class:`FreeDuration`) at a step of its own or the
problem's; the functions here turn intervals' steps into the nodes' times and weights that the
rows, the cost, the warm start and the verifier read.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Phase:
    """A stretch of the motion with a fixed set of contact groups; ``duration`` in seconds, or a range
    (lower, upper) that makes it a decision of the NLP; ``h`` its own step in seconds (None: the
    problem's), e.g. a fine step in a flight only. A phase with a duration range gets its nominal
    duration (the range's middle) over its step intervals, rounded, and each of them lasts the
    duration the solver finds over that count."""

    contacts: tuple[str, ...]
    duration: float | tuple[float, float]
    h: float | None = None

    def step(self, default: float) -> float:
        """The phase's step: its own, else ``default`` (the problem's)."""
        return float(default if self.h is None else self.h)

    @property
    def duration_range(self) -> tuple[float, float] | None:
        """(lower, upper) s of a duration that is a decision; None for a fixed one."""
        return None if np.ndim(self.duration) == 0 else (float(self.duration[0]), float(self.duration[1]))

    @property
    def nominal_duration(self) -> float:
        """The duration, or the middle of its range (the warm start's)."""
        bounds = self.duration_range
        return float(self.duration) if bounds is None else 0.5 * (bounds[0] + bounds[1])


@dataclass(frozen=True)
class FreeDuration:
    """A phase whose duration is a decision: intervals ``first`` .. ``first + count`` of the problem,
    each lasting the duration over ``count``, the duration within ``lower`` .. ``upper`` s."""

    phase: int
    first: int
    count: int
    lower: float
    upper: float


def node_steps(steps: np.ndarray) -> np.ndarray:
    """(N+1,) the time each node's accelerations and forces act over, s, given the N intervals' steps: from
    the middle of the interval before it to the middle of the one after, (h_{k-1} + h_k) / 2 (the end
    nodes: their one interval's step; h exactly where the steps are equal). With semi-implicit Euler,
    v_{k+1} - v_k is this times a_k (v_{k+1}: the velocity over interval k)."""
    return 0.5 * (np.concatenate([steps[:1], steps]) + np.concatenate([steps, steps[-1:]]))


class TimeGrid:
    """A trajectory's clock: its node times, each interval's step h_k, and each node's hold, the time its
    accelerations, torques and forces act over as the verifier and Euler's integration read them: from the
    middle of the interval before the node to the middle of the one after, t_k - h_{k-1}/2 .. t_k + h_k/2
    (h_{-1} = h_0, h_N = h_{N-1}; :func:`node_steps` long). The holds tile the trajectory: each holds the
    times nearer to its node than to any other, whatever the steps."""

    def __init__(self, times: np.ndarray):
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or len(times) < 2:
            raise ValueError("a time grid needs at least two node times")
        steps = np.diff(times)
        if not np.all(steps > 0):
            raise ValueError(f"node times must increase; the smallest step is {steps.min():.6g} s")
        self.times, self.steps = times, steps
        #: (N+1,) h_{k-1}, the step of the interval before each node (h_0 before node 0)
        self.steps_before = np.concatenate([steps[:1], steps])
        #: (N+1,) each node's hold, s
        self.holds = node_steps(steps)
        #: (N+1,) when each node's hold starts, t_k - h_{k-1}/2 (where a force it starts or ends does)
        self.hold_starts = times - 0.5 * self.steps_before

    def node_at(self, t: float) -> int:
        """The node whose hold holds time t (node 0 before it, the last node after the end)."""
        return int(np.clip(np.searchsorted(self.hold_starts, t, side="right") - 1, 0, len(self.times) - 1))

    def elapsed(self, t: float, k: int) -> float:
        """The time since node k's hold started, at time t (t read as the first node's time before it)."""
        return max(float(t), float(self.times[0])) - float(self.hold_starts[k])

    def past_end(self, t: float) -> bool:
        """Whether t is at or past the last node's time."""
        return float(t) >= float(self.times[-1])


def average_weights(steps: np.ndarray) -> np.ndarray:
    """(N,) the weight of b(q_k, v_{k+1}) in node k's ``average`` dynamics (:data:`DYNAMICS_FORMS`),
    h_k / (h_{k-1} + h_k) with h_{-1} = h_0; b(q_k, v_k) has the rest. Each velocity acts over half its
    interval on either side of the node; exactly 1/2 where the steps are equal."""
    return steps / (np.concatenate([steps[:1], steps[:-1]]) + steps)


def average_weight_sensitivity(steps: np.ndarray, sensitivity: np.ndarray) -> np.ndarray:
    """(N, free steps) the derivatives of :func:`average_weights` by the free steps, given d h_k / d h_c
    (``sensitivity``, (N, free steps)): (h_{k-1} dh_k - h_k dh_{k-1}) / (h_{k-1} + h_k)^2 (0 at node 0,
    whose weight is 1/2 whatever its step)."""
    before = np.concatenate([steps[:1], steps[:-1]])
    before_sensitivity = np.concatenate([sensitivity[:1], sensitivity[:-1]])
    return (before[:, None] * sensitivity - steps[:, None] * before_sensitivity) / ((before + steps) ** 2)[:, None]


def phase_nodes(phases: list[Phase], h: float) -> list[int]:
    """Intervals per phase: its nominal duration / its step (its own, else h; a whole number for a fixed
    duration: :func:`build_problem` checks it; rounded for a range), at least one each."""
    return [max(1, int(round(phase.nominal_duration / phase.step(h)))) for phase in phases]


def scale_steps(phases: list[Phase], factor: float) -> list[Phase]:
    """The phases with their own steps multiplied by ``factor`` (with the problem's h, every step is)."""
    return [phase if phase.h is None else Phase(phase.contacts, phase.duration, phase.h * factor) for phase in phases]


def check_duration(phase: Phase, index: int) -> None:
    """Raise ValueError unless the phase's duration is a positive number or a range 0 < lower < upper."""
    if np.ndim(phase.duration) == 0:
        if not (np.isfinite(phase.duration) and phase.duration > 0):
            raise ValueError(f"phase {index} has non-positive duration {phase.duration}")
        return
    bounds = np.asarray(phase.duration, dtype=float)
    if bounds.shape != (2,) or not np.all(np.isfinite(bounds)) or not 0 < bounds[0] < bounds[1]:
        raise ValueError(f"phase {index}: a duration range must be [lower, upper] with 0 < lower < upper s, got {list(phase.duration)}")


def check_total_duration(total: tuple[float, float] | None, phases: list[Phase]) -> tuple[float, float] | None:
    """The total-duration bounds as floats; ValueError unless lower <= upper and the phases' ranges can meet them."""
    if total is None:
        return None
    low, high = (float(b) for b in total)
    if not (np.isfinite(low) and np.isfinite(high) and 0 <= low <= high):
        raise ValueError(f"total_duration must be [lower, upper] with 0 <= lower <= upper s, got {list(total)}")
    ranges = [phase.duration_range or (phase.duration, phase.duration) for phase in phases]
    shortest, longest = sum(r[0] for r in ranges), sum(r[1] for r in ranges)
    if longest < low - 1e-12 or shortest > high + 1e-12:
        raise ValueError(f"total_duration [{low:g}, {high:g}] s cannot be met: the phases last {shortest:g} to {longest:g} s")
    return low, high
