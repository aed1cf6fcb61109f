"""Finite-difference helpers shared by the test suite.

``jacobian_fd(f, x, eps)`` takes a function of a 1-D numpy vector returning a 1-D
vector (or anything ``np.ravel`` turns into one) and returns the central-difference
Jacobian ``(f.size, x.size)``. ``assert_jacobian_close`` compares an analytic
Jacobian against it with the relative bound stated below.
"""

from __future__ import annotations

import numpy as np


def jacobian_fd(f, x, eps=1e-6):
    """Central differences: column i is (f(x + eps_i e_i) - f(x - eps_i e_i)) / (2 eps_i).

    ``eps`` is a scalar or an array broadcastable to ``x`` (a step per coordinate).
    Truncation error is O(eps^2 |f'''|), round-off O(1e-16 |f| / eps): eps ~ 1e-6 on
    quantities of order one gives about 1e-10.
    """
    x = np.asarray(x, dtype=float).ravel()
    steps = np.broadcast_to(np.asarray(eps, dtype=float), x.shape)
    columns = []
    for i, step in enumerate(steps):
        dx = np.zeros_like(x)
        dx[i] = step
        columns.append((np.ravel(f(x + dx)) - np.ravel(f(x - dx))) / (2.0 * step))
    return np.stack(columns, axis=1)


def jacobian_error(analytic, numeric):
    """max|A - N| / max(1, max|N|): absolute error for small Jacobians, relative for large ones."""
    analytic, numeric = np.asarray(analytic, dtype=float), np.asarray(numeric, dtype=float)
    return float(np.max(np.abs(analytic - numeric), initial=0.0) / max(1.0, np.max(np.abs(numeric), initial=0.0)))


def assert_jacobian_close(analytic, numeric, rtol=1e-6):
    """Assert equal shapes and ``max|A - N| / max(1, max|N|) <= rtol``.

    The denominator makes the bound absolute (``rtol``) where the Jacobian entries
    are at most one and relative to the largest entry where they are larger.
    """
    analytic, numeric = np.asarray(analytic, dtype=float), np.asarray(numeric, dtype=float)
    assert analytic.shape == numeric.shape, f"shape {analytic.shape} != finite-difference shape {numeric.shape}"
    assert np.all(np.isfinite(analytic)), f"non-finite analytic Jacobian:\n{analytic}"
    error = jacobian_error(analytic, numeric)
    if error > rtol:
        worst = np.unravel_index(np.argmax(np.abs(analytic - numeric)), analytic.shape)
        raise AssertionError(
            f"Jacobian relative error {error:.3e} > {rtol:.1e}; worst entry {worst}: "
            f"analytic {analytic[worst]:.10g}, finite difference {numeric[worst]:.10g}\n"
            f"analytic:\n{analytic}\nfinite difference:\n{numeric}"
        )
