"""What decides a solve's path besides its inputs: the CPU, the BLAS and its threads, the library versions.

The same NLP from the same start can take another path on another machine: the floating-point sums
of BLAS and MUMPS depend on the CPU's vector units and the thread count, and the results on the
libraries' versions. :func:`environment` is recorded in every summary.json and every study row, so a
count that does not repeat can be traced to what differed.
"""

from __future__ import annotations

import functools
import os
import platform
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: The CPU flags that change which kernels BLAS and MUMPS run (x86; ARM reports its own).
VECTOR_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_vnni", "amx_tile", "asimd", "sve")

#: The environment variables that set BLAS's and OpenMP's thread counts.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@functools.cache
def environment() -> dict[str, Any]:
    """The machine and libraries of this process, JSON-ready (computed once per process)."""
    import cyipopt
    import pinocchio
    import scipy

    cpu, flags = _cpu()
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    ipopt, solver, solver_version = _ipopt_banner()
    return {
        "cpu": cpu,
        "vector_flags": [flag for flag in VECTOR_FLAGS if flag in flags],
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "blas": f"{blas.get('name', 'unknown')} {blas.get('version', '')}".strip(),
        "thread_variables": {name: os.environ.get(name) for name in THREAD_VARIABLES},
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pinocchio.__version__,
        "cyipopt": cyipopt.__version__,
        "ipopt": ipopt,
        "linear_solver": f"{solver} {solver_version}".strip(),
    }


def describe(env: dict[str, Any]) -> str:
    """One line for a report: CPU (flags, cores), BLAS, the versions."""
    flags = ",".join(env.get("vector_flags") or []) or "no vector flags"
    return (f"{env.get('cpu')} ({flags}; {env.get('cores')} cores), {env.get('blas')}, numpy {env.get('numpy')}, "
            f"scipy {env.get('scipy')}, Pinocchio {env.get('pinocchio')}, Ipopt {env.get('ipopt')} with {env.get('linear_solver')}")


def _cpu() -> tuple[str, set[str]]:
    """The CPU's model name and flags from /proc/cpuinfo (Linux), else what the platform module says."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown", set()
    model = re.search(r"^(?:model name|Model|cpu model)\s*:\s*(.+)$", text, re.M)
    flags = re.search(r"^(?:flags|Features)\s*:\s*(.+)$", text, re.M)
    return (model.group(1).strip() if model else platform.processor() or "unknown"), set(flags.group(1).split() if flags else ())


def _ipopt_banner() -> tuple[str, str, str]:
    """(Ipopt's version, its linear solver, that solver's version), from the banner of a one-variable solve
    (cyipopt exposes Ipopt's version, not MUMPS's)."""
    import cyipopt

    class Square:
        def objective(self, x):
            return float(x[0] ** 2)

        def gradient(self, x):
            return 2.0 * x

    with tempfile.TemporaryDirectory() as folder:
        log = os.path.join(folder, "ipopt.txt")
        problem = cyipopt.Problem(n=1, m=0, problem_obj=Square(), lb=[-1.0], ub=[1.0])
        for key, value in (("print_level", 0), ("sb", "yes"), ("output_file", log), ("file_print_level", 5),
                           ("hessian_approximation", "limited-memory"), ("max_iter", 1)):
            problem.add_option(key, value)
        problem.solve(np.array([0.5]))
        text = Path(log).read_text()
    found = re.search(r"Ipopt version (\S+), running with linear solver (\S+)\s*(\S*)\.", text)
    if not found:
        return ".".join(map(str, cyipopt.IPOPT_VERSION)), "unknown", ""
    return found.group(1).rstrip(","), found.group(2), found.group(3)
