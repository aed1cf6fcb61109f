"""Lie-group helpers: skew matrices, quaternion products, and SE(3) right Jacobians accurate at every angle.

``pin.Jexp6`` / ``pin.Jlog6`` (Pinocchio 4.1) switch to their Taylor series
only below a rotation angle of 1.2e-4; just above it, one coefficient of the
linear-angular block is computed as a difference of nearly equal terms (at
angle 3e-4 it comes out 2.6e5 instead of 1/360), so that block is wrong by up
to 5e-5 per metre of translation for angles up to ~1e-3 -- exactly where a
standing robot's base is. Below an angle of 1e-2 these functions recompute
that block with the series; above it Pinocchio's result is accurate (its
error falls like angle^-4: 2e-8 at 1e-3) and is returned as it is.

    exp6(xi + d) ~ exp6(xi) exp6(jexp6(xi) d)       (right Jacobian)
    jlog6(M) = jexp6(log6(M))^-1
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

SERIES_BELOW = 1e-2


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x such that skew(w) @ u = w x u."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def quat_left(q: np.ndarray) -> np.ndarray:
    """4x4 matrix with quat_left(q) @ p = q (x) p, quaternions x, y, z, w."""
    v, s = q[:3], q[3]
    out = np.empty((4, 4))
    out[:3, :3] = s * np.eye(3) + skew(v)
    out[:3, 3] = v
    out[3, :3] = -v
    out[3, 3] = s
    return out


def quat_right(p: np.ndarray) -> np.ndarray:
    """4x4 matrix with quat_right(p) @ q = q (x) p, quaternions x, y, z, w."""
    v, s = p[:3], p[3]
    out = np.empty((4, 4))
    out[:3, :3] = s * np.eye(3) - skew(v)
    out[:3, 3] = v
    out[3, :3] = -v
    out[3, 3] = s
    return out


def normalize_quat(rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rho / |rho|, d(rho / |rho|)/d rho) with the (4, 4) Jacobian (I - u u^T) / |rho|."""
    norm = np.linalg.norm(rho)
    if not np.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"quaternion {rho} cannot be normalised")
    unit = rho / norm
    return unit, (np.eye(4) - np.outer(unit, unit)) / norm


def quat_tangent(unit: np.ndarray) -> np.ndarray:
    """(4, 3) G with d rho = 1/2 G delta_ang for rho -> rho (x) exp(delta_ang); G^T G = I."""
    return quat_left(unit)[:, :3]


def inverse_adjoint(twist_times_h: np.ndarray) -> np.ndarray:
    """Ad(exp6(V h)^-1), the (6, 6) map taking a perturbation of M to one of M exp6(V h)."""
    return pin.exp6(twist_times_h).inverse().action


def _coupling(omega: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The (3, 3) linear-angular coupling of SE(3)'s log Jacobian for a rotation vector omega of angle
    t < 1e-2 and translation p:

        1/2 [p]x + beta' w.p w w^T - (t^2 beta' + 2 beta) p w^T + beta (w.p I + w p^T),

    with beta = 1/t^2 - sin t / (2 t (1 - cos t)) and beta' (here beta'/t) by their series
    (truncation error below 1e-16). Written with scalars: this runs once per node and call.
    """
    w0, w1, w2 = (float(c) for c in omega)
    p0, p1, p2 = (float(c) for c in p)
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    beta = 1 / 12 + t2 / 720 + t2 * t2 / 30240
    beta_dot = 1 / 360 + t2 / 7560 + t2 * t2 / 201600
    w_p = w0 * p0 + w1 * p1 + w2 * p2
    a, c, d = beta_dot * w_p, t2 * beta_dot + 2 * beta, w_p * beta
    w, q = (w0, w1, w2), (p0, p1, p2)
    out = [[a * w[i] * w[j] - c * q[i] * w[j] + beta * w[i] * q[j] for j in range(3)] for i in range(3)]
    out[0][0] += d
    out[1][1] += d
    out[2][2] += d
    out[0][1] -= 0.5 * p2
    out[0][2] += 0.5 * p1
    out[1][0] += 0.5 * p2
    out[1][2] -= 0.5 * p0
    out[2][0] -= 0.5 * p1
    out[2][1] += 0.5 * p0
    return np.array(out)


def jexp6(xi: np.ndarray) -> np.ndarray:
    """(6, 6) right Jacobian of exp6 at xi (linear, angular)."""
    xi = np.asarray(xi, dtype=float)
    out = pin.Jexp6(xi)
    if xi[3:] @ xi[3:] >= SERIES_BELOW**2:
        return out
    rotation_jacobian = out[3:, 3:]
    out[:3, 3:] = -rotation_jacobian @ _coupling(xi[3:], rotation_jacobian.T @ xi[:3])
    return out


def jlog6(pose: pin.SE3) -> np.ndarray:
    """(6, 6) inverse right Jacobian at log6(pose)."""
    out = pin.Jlog6(pose)
    omega = pin.log3(pose.rotation)
    if omega @ omega < SERIES_BELOW**2:
        out[:3, 3:] = _coupling(omega, pose.translation) @ out[:3, :3]
    return out
