"""Dump or compare what the transcription evaluates, to show that a refactoring changed nothing.

    python bench/equivalence.py dump DIR [TASK ...]      # from the code to keep as reference
    python bench/equivalence.py compare DIR [TASK ...]   # the code now against DIR

For every study task (or each TASK named: a shipped example or a task file) x representation, at the warm start and at the warm start
plus N(0, 0.01^2) noise (seed 0): the constraint vector, the Jacobian's entries
as (row, col) -> value (so that a reordering of the data array is no failure),
the constraint and variable bounds, the row labels, the cost and its gradient.
``compare`` prints the largest relative difference of each and fails on any
above 1e-15 or on a different sparsity pattern.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # this source tree's lietraj, not an installed one

from lietraj.representations import REPRESENTATIONS
from lietraj.tasks import STUDY_TASKS, load_problem
from lietraj.transcription import Transcription
from lietraj.warmstart import initial_guess


def jacobian_entries(t, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(keys row * n + col sorted, values in that order) of the Jacobian at z."""
    if hasattr(t, "build_pattern"):  # the code before the split
        pattern, data = t.build_pattern()
        data = t.jacobian(z, data)
    else:
        pattern, data = t.pattern, t.jacobian(z)
    keys = pattern.rows.astype(np.int64) * t.n_variables + pattern.cols
    order = np.argsort(keys)
    return keys[order], np.array(data)[order]


def evaluate(task: str, rep: str) -> dict[str, np.ndarray]:
    problem = load_problem(task, rep)
    t = Transcription(problem)
    z0 = initial_guess(t.layout)
    out = {}
    for name, z in (("warm", z0), ("perturbed", z0 + np.random.default_rng(0).normal(0.0, 0.01, z0.shape))):
        out[f"{name}_g"] = t.constraints(z, np.zeros(t.n_constraints)).copy()
        out[f"{name}_keys"], out[f"{name}_jac"] = jacobian_entries(t, z)
        out[f"{name}_grad"] = t.cost_gradient(z, np.zeros(t.n_variables)).copy()
        out[f"{name}_cost"] = np.array(t.cost(z))
    out["lower"], out["upper"] = t.constraint_lower, t.constraint_upper
    out["var_low"], out["var_high"] = t.variable_bounds()
    out["labels"] = np.array(json.dumps([[l.kind, l.node, l.point, l.start, l.stop] for l in t.row_labels]))
    return out


def relative(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    diff = np.where(both_inf, 0.0, np.abs(a - b))
    return float(np.max(diff / np.maximum(1e-300, np.where(both_inf, 1.0, np.abs(b))), initial=0.0))


def main() -> int:
    if len(sys.argv) < 3 or sys.argv[1] not in ("dump", "compare"):
        print(__doc__)
        return 2
    import lietraj

    print(f"lietraj from {Path(lietraj.__file__).parent}")
    mode, directory = sys.argv[1], Path(sys.argv[2])
    directory.mkdir(parents=True, exist_ok=True)
    worst: dict[str, float] = {}
    failed = False
    for task in sys.argv[3:] or STUDY_TASKS:
        for rep in REPRESENTATIONS:
            now = evaluate(task, rep)
            path = directory / f"{task}-{rep}.npz"
            if mode == "dump":
                np.savez(path, **now)
                print(f"dumped {path}", flush=True)
                continue
            ref = dict(np.load(path))
            line = []
            for key, value in now.items():
                if key.endswith("_keys") or key == "labels":
                    same = np.array_equal(value, ref[key])
                    failed |= not same
                    line.append(f"{key} {'same' if same else 'DIFFERENT'}")
                    continue
                error = relative(value, ref[key]) if value.shape == ref[key].shape else np.inf
                worst[key] = max(worst.get(key, 0.0), error)
                failed |= error > 1e-15
            print(f"{task:<10} {rep:<6} " + ", ".join(line), flush=True)
    if mode == "compare":
        print("largest relative differences: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
        print("FAILED" if failed else "identical within 1e-15")
    return int(failed)


if __name__ == "__main__":
    sys.exit(main())
