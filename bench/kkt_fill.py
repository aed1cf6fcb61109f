"""Why a solve's cost grows faster than its horizon: MUMPS's delayed pivots against N.

    pip install . && python bench/kkt_fill.py [--h 0.05 0.025 0.0125 0.00625] [--symbolic]

The big jump (se3, average dynamics) at each step h. For the KKT matrix of
Ipopt's first factorisation (its least-squares multipliers, at the warm start:
[[I, J^T], [J, 0]] with the slacks), factored by Ipopt's MUMPS, prints:

* ``est. M``: MUMPS's analysis estimate of the factor's entries (its ordering's fill);
* ``delayed``: pivots MUMPS's threshold pivoting delayed (INFOG(13));
* ``INFO(9) M``: the factor's entries actually stored; ``s``: the factorisation's wall time;
* ``null``: the negative eigenvalues missing from the inertia Ipopt expects (the
  constraint Jacobian's rank deficiency, as MUMPS sees it);

with Ipopt's default treatment of the fixed variables (``make_parameter``: removed,
as the study runs), with the contact heights (z of a point in contact, fixed to the
ground) kept as variables with bounds 1e-8 apart, and with
``fixed_variable_treatment relax_bounds`` (every fixed variable kept). Then the rank
of one stance node's kinematics rows in the joint coordinates: a foot's four corners
are 12 rows on the foot's 6 degrees of freedom, so with the heights fixed and the
corners' ground positions tied from node to node (no slip), every stance node after
the first adds 6 dependent equality rows per foot.

``--symbolic``: the fill of the same pattern (K = [[I, J^T], [J, -I]], fixed variables
removed) under three orders, by scipy's SuperLU without pivoting: variables and rows
node by node, reverse Cuthill-McKee, SuperLU's minimum degree (L + U: twice a
symmetric factor's entries).
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time

os.environ.setdefault("GFORTRAN_UNBUFFERED_PRECONNECTED", "y")  # MUMPS's statistics reach its log before it is read

import cyipopt
import numpy as np
import scipy.sparse as sp

from lietraj.tasks import load_problem
from lietraj.transcription import Transcription
from lietraj.warmstart import initial_guess


class _Fixed:
    """A cyipopt problem with a constant Jacobian J and constraint values 0: Ipopt's first KKT matrix of the real one."""

    def __init__(self, J: sp.coo_matrix):
        self.J = J

    def objective(self, x):
        return 0.5 * x @ x

    def gradient(self, x):
        return x

    def constraints(self, x):
        return np.zeros(self.J.shape[0])

    def jacobianstructure(self):
        return self.J.row, self.J.col

    def jacobian(self, x):
        return self.J.data


def mumps_first_factorization(J, cl, cu, xl, xu, x0, **options) -> dict:
    """MUMPS's statistics of Ipopt's first factorisation for this Jacobian and these bounds."""
    J = J.tocoo()
    problem = cyipopt.Problem(n=J.shape[1], m=J.shape[0], problem_obj=_Fixed(J), lb=xl, ub=xu, cl=cl, cu=cu)
    folder = tempfile.mkdtemp()
    ipopt_log, mumps_log = os.path.join(folder, "ipopt.txt"), os.path.join(folder, "mumps.txt")
    settings = dict(hessian_approximation="limited-memory", nlp_scaling_method="none", max_iter=0, print_level=0, sb="yes",
                    output_file=ipopt_log, file_print_level=7, mumps_print_level=2, **options)
    for key, value in settings.items():
        problem.add_option(key, value)
    stdout = os.dup(1)  # MUMPS writes its statistics to the process's stdout
    with open(mumps_log, "w") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            problem.solve(x0)
            del problem  # MUMPS's last words (its JOB = -2) go to the log too
        finally:
            os.dup2(stdout, 1)
            os.close(stdout)
    ipopt_text, mumps_text = open(ipopt_log).read(), open(mumps_log).read()

    def first(pattern, text, kind=float):
        found = re.search(pattern, text)
        return kind(found.group(1).replace("D", "e")) if found else float("nan")

    return dict(estimate=first(r"Real space for factors\s+\(estimated\)\s*=\s*(\d+)", mumps_text),
                delayed=first(r"Number of delayed pivots\s*=\s*(\d+)", mumps_text, int),
                info9=first(r"INFO\(9\)\) = (\d+)", ipopt_text),
                seconds=first(r"Elapsed time in factorization driver=\s*([\d.]+)", mumps_text),
                null=int(first(r"numberOfNegEVals = (\d+)", ipopt_text, int) - first(r"negevals_ = (\d+)", ipopt_text, int))
                if "negevals_" in ipopt_text else 0,
                ordering=first(r"pivot_order (\d+)", ipopt_text, int))


def big_jump(h: float):
    problem = load_problem("big-jump", "se3", h=h, dynamics="average")
    t = Transcription(problem)
    z = initial_guess(t.layout)
    t.constraints(z, np.zeros(t.n_constraints))
    J = sp.csr_matrix((t.jacobian(z), (t.pattern.rows, t.pattern.cols)), shape=(t.n_constraints, t.n_variables))
    return problem, t, J, z


def kinematics_rank(t: Transcription, J: sp.csr_matrix) -> tuple[int, int, int]:
    """(node, rows, rank) of the kinematics rows in the joint coordinates at the middle node of the first stance."""
    lay = t.layout
    low, high = t.variable_bounds()
    in_contact = lay.active.sum(axis=1)
    stance = np.flatnonzero(in_contact == in_contact.max())
    first_run = np.split(stance, np.flatnonzero(np.diff(stance) > 1) + 1)[0]
    node = int(first_run[len(first_run) // 2])
    rows = [r for label in lay.rows_of("kinematics", node) for r in range(label.start, label.stop)]
    columns = np.concatenate([lay.base_idx[node], lay.joint_idx[node]])
    block = J[rows][:, columns[low[columns] != high[columns]]].toarray()
    return node, len(rows), int(np.linalg.matrix_rank(block))


def symbolic_fill(t: Transcription, J: sp.csr_matrix) -> dict[str, float]:
    """nnz(L + U) in millions of K's pattern (fixed variables removed) under three orders."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    from scipy.sparse.linalg import splu

    lay = t.layout
    low, high = t.variable_bounds()
    keep = low != high
    pattern = (J[:, keep] != 0).astype(float)
    m, n = pattern.shape
    K = sp.bmat([[sp.eye(n), pattern.T], [pattern, -sp.eye(m)]]).tocsc()
    column_node = np.empty(t.n_variables)
    for k in range(lay.n_nodes):
        for block in (lay.base_idx, lay.joint_idx, lay.vel_idx, lay.acc_idx):
            column_node[block[k]] = k
    column_node[lay.force_cols] = column_node[lay.pos_cols] = lay.pair_node[:, None]
    row_node = np.empty(m)
    for label in lay.row_labels:
        row_node[label.start:label.stop] = min(max(label.node, 0), lay.n_nodes - 1) + 0.5
    chain = np.argsort(np.concatenate([column_node[keep], row_node]), kind="stable")
    out = {}
    for name, order in (("chain", chain), ("rcm", reverse_cuthill_mckee(K.tocsr(), symmetric_mode=True))):
        lu = splu(K[order][:, order].tocsc(), permc_spec="NATURAL", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        out[name] = (lu.L.nnz + lu.U.nnz) / 1e6
    lu = splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    out["min. degree"] = (lu.L.nnz + lu.U.nnz) / 1e6
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--h", type=float, nargs="+", default=[0.05, 0.025, 0.0125, 0.00625])
    parser.add_argument("--symbolic", action="store_true", help="also the symbolic fill of three orders (SuperLU)")
    args = parser.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}: big-jump se3, average dynamics; Ipopt's first factorisation")
    variants = ("removed (study)", "heights kept", "relax_bounds")
    print(f"{'h':>8} {'N':>4} {'vars':>6} | " + " | ".join(f"{v:^36}" for v in variants))
    print(f"{'':>8} {'':>4} {'':>6} | " + " | ".join(f"{'est. M':>7} {'delayed':>7} {'INFO(9) M':>9} {'s':>5} {'null':>4}" for _ in variants))
    for h in args.h:
        problem, t, J, z = big_jump(h)
        cl, cu = t.constraint_lower, t.constraint_upper
        low, high = t.variable_bounds()
        heights = np.zeros(t.n_variables, dtype=bool)
        heights[t.layout.pos_cols[:, 2]] = True
        heights &= low == high
        cells = []
        for name in variants:
            lo, hi, options = low, high, {}
            if name == "heights kept":
                lo, hi = np.where(heights, low - 0.5e-8, low), np.where(heights, high + 0.5e-8, high)
            elif name == "relax_bounds":
                options = {"fixed_variable_treatment": "relax_bounds"}
            s = mumps_first_factorization(J, cl, cu, lo, hi, z, **options)
            cells.append(f"{s['estimate'] / 1e6:7.2f} {s['delayed']:7d} {s['info9'] / 1e6:9.2f} {s['seconds']:5.1f} {s['null']:4d}")
        print(f"{h:8.5f} {problem.n_nodes:4d} {t.n_variables:6d} | " + " | ".join(cells), flush=True)
        if h == args.h[0]:
            node, rows, rank = kinematics_rank(t, J)
            print(f"#   kinematics rows at node {node} (both feet in contact), in the base and joint coordinates: {rows} rows, rank {rank}")
    if args.symbolic:
        print("# symbolic nnz(L+U), millions (K's pattern, fixed variables removed; SuperLU, no pivoting)")
        for h in args.h:
            problem, t, J, z = big_jump(h)
            fill = symbolic_fill(t, J)
            print(f"{h:8.5f} {problem.n_nodes:4d} " + " ".join(f"{name} {value:6.2f}" for name, value in fill.items()), flush=True)


if __name__ == "__main__":
    main()
