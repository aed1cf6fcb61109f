"""Lie-group helpers: skew matrices, quaternion products, and SE(3) right Jacobians accurate at every angle.

``pin.Jexp6`` / ``pin.Jlog6`` (Pinocchio 4.1) switch to their Taylor series
only below a rotation angle of 1.2e-4; just above it, one coefficient of the
linear-angular block is computed as a difference of nearly equal terms (at
angle 3e-4 it comes out 2.6e5 instead of 1/360), so that block is wrong by up
to 5e-5 per metre of translation for angles up to ~1e-3 -- exactly where a
standing robot's base is. These functions take Pinocchio's result and
recompute that block with the series below 1e-2 and the closed form above.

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


def _coefficients(angle: float) -> tuple[float, float]:
    """beta = 1/t^2 - sin t / (2 t (1 - cos t)) and beta'/t, by series below 1e-2 (error < 1e-16)."""
    if angle < SERIES_BELOW:
        t2 = angle * angle
        return 1 / 12 + t2 / 720 + t2 * t2 / 30240, 1 / 360 + t2 / 7560 + t2 * t2 / 201600
    s, c = np.sin(angle), np.cos(angle)
    half = 1 / (2 * (1 - c))
    return 1 / angle**2 - s / angle * half, -2 / angle**4 + (1 + s / angle) / angle**2 * half


def _coupling(omega: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The (3, 3) linear-angular coupling of SE(3)'s log Jacobian for rotation vector omega, translation p."""
    angle = float(np.linalg.norm(omega))
    beta, beta_dot = _coefficients(angle)
    w_p = float(omega @ p)
    return (
        0.5 * skew(p)
        + beta_dot * w_p * np.outer(omega, omega)
        - (angle * angle * beta_dot + 2 * beta) * np.outer(p, omega)
        + w_p * beta * np.eye(3)
        + beta * np.outer(omega, p)
    )


def jexp6(xi: np.ndarray) -> np.ndarray:
    """(6, 6) right Jacobian of exp6 at xi (linear, angular)."""
    xi = np.asarray(xi, dtype=float)
    out = np.array(pin.Jexp6(xi))
    rotation_jacobian = out[3:, 3:]
    out[:3, 3:] = -rotation_jacobian @ _coupling(xi[3:], rotation_jacobian.T @ xi[:3])
    return out


def jlog6(pose: pin.SE3) -> np.ndarray:
    """(6, 6) inverse right Jacobian at log6(pose)."""
    out = np.array(pin.Jlog6(pose))
    out[:3, 3:] = _coupling(pin.log3(pose.rotation), pose.translation) @ out[:3, :3]
    return out
