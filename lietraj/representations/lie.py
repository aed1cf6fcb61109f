"""Batched Lie-group helpers: skew matrices, quaternion products, SE(3) right Jacobians.

Every function takes stacks: (..., 3) vectors, (n, 6) twists, lists of ``pin.SE3``.
Quaternions are x, y, z, w (Pinocchio's order); twists are linear then angular.

``pin.Jexp6`` / ``pin.Jlog6`` (Pinocchio 4.1) switch to their Taylor series
only below a rotation angle of 1.2e-4; just above it, one coefficient of the
linear-angular block is computed as a difference of nearly equal terms (at
angle 3e-4 it comes out 2.6e5 instead of 1/360), so that block is wrong by up
to 5e-5 per metre of translation for angles up to ~1e-3 -- exactly where a
standing robot's base is. Below an angle of 1e-2, :func:`jexp6` and
:func:`jlog6` compute the whole Jacobian from its series in numpy, for all
such nodes at once (no binding call per node; truncation error below 1e-16);
above it Pinocchio's result is accurate (its error falls like angle^-4: 2e-8
at 1e-3) and is used.

    exp6(xi + d) ~ exp6(xi) exp6(jexp6(xi) d)       (right Jacobian)
    jlog6(M) = jexp6(log6(M))^-1
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

SERIES_BELOW = 1e-2


class UndefinedPose(ValueError):
    """Coordinates that name no pose (a zero or non-finite quaternion): an iterate to step back from."""


def skew(w: np.ndarray) -> np.ndarray:
    """(..., 3, 3) [w]x with skew(w) @ u = w x u."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return out


def quat_left(q: np.ndarray) -> np.ndarray:
    """(..., 4, 4) with quat_left(q) @ p = q (x) p."""
    v, s = q[..., :3], q[..., 3]
    out = np.empty(q.shape[:-1] + (4, 4))
    out[..., :3, :3] = s[..., None, None] * np.eye(3) + skew(v)
    out[..., :3, 3] = v
    out[..., 3, :3] = -v
    out[..., 3, 3] = s
    return out


def quat_right(p: np.ndarray) -> np.ndarray:
    """(..., 4, 4) with quat_right(p) @ q = q (x) p."""
    v, s = p[..., :3], p[..., 3]
    out = np.empty(p.shape[:-1] + (4, 4))
    out[..., :3, :3] = s[..., None, None] * np.eye(3) - skew(v)
    out[..., :3, 3] = v
    out[..., 3, :3] = -v
    out[..., 3, 3] = s
    return out


def quat_tangent(unit: np.ndarray) -> np.ndarray:
    """(..., 4, 3) G with d rho = 1/2 G delta_ang for rho -> rho (x) exp(delta_ang); G^T G = I."""
    return quat_left(unit)[..., :, :3]


def normalize_quat(rho: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rho / |rho| (..., 4), its Jacobian (I - u u^T) / |rho| (..., 4, 4), |rho| (...,))."""
    norm = np.linalg.norm(rho, axis=-1)
    if not np.all(np.isfinite(norm)) or np.any(norm < 1e-12):
        raise UndefinedPose("a quaternion coordinate cannot be normalised (zero or not finite)")
    unit = rho / norm[..., None]
    jac = (np.eye(4) - unit[..., :, None] * unit[..., None, :]) / norm[..., None, None]
    return unit, jac, norm


def quat_matrix(unit: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions."""
    x, y, z, w = (unit[..., i] for i in range(4))
    out = np.empty(unit.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def actions(poses: list[pin.SE3]) -> np.ndarray:
    """(n, 6, 6) adjoint matrices of poses."""
    return np.array([pose.action for pose in poses])


def _coupling(omega: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(n, 3, 3) linear-angular coupling of SE(3)'s log Jacobian for rotation vectors omega of angle
    t < 1e-2 and translations p (n, 3):

        1/2 [p]x + beta' w.p w w^T - (t^2 beta' + 2 beta) p w^T + beta (w.p I + w p^T),

    with beta = 1/t^2 - sin t / (2 t (1 - cos t)) and beta' (here beta'/t) by their series
    (truncation error below 1e-16); evaluated as 1/2 [p]x + a w^T + b p^T + c I.
    """
    t2 = np.einsum("ni,ni->n", omega, omega)
    beta = 1 / 12 + t2 / 720 + t2 * t2 / 30240
    beta_dot = 1 / 360 + t2 / 7560 + t2 * t2 / 201600
    w_p = np.einsum("ni,ni->n", omega, p)
    a = (beta_dot * w_p)[:, None] * omega - (t2 * beta_dot + 2 * beta)[:, None] * p
    out = 0.5 * skew(p) + a[:, :, None] * omega[:, None, :] + (beta[:, None] * omega)[:, :, None] * p[:, None, :]
    out[:, [0, 1, 2], [0, 1, 2]] += (w_p * beta)[:, None]
    return out


def _series_so3(omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Jr, Jr^-1), SO(3)'s right Jacobian and its inverse, (n, 3, 3) at rotation vectors of angle t < 1e-2:
    Jr = I - (1 - cos t)/t^2 [w]x + (t - sin t)/t^3 [w]x^2, Jr^-1 = I + 1/2 [w]x + beta [w]x^2, by their series."""
    t2 = np.einsum("ni,ni->n", omega, omega)[:, None, None]
    w = skew(omega)
    w2 = w @ w
    eye = np.eye(3)
    jr = eye - (0.5 - t2 * (1 / 24 - t2 / 720)) * w + (1 / 6 - t2 * (1 / 120 - t2 / 5040)) * w2
    jr_inv = eye + 0.5 * w + (1 / 12 + t2 * (1 / 720 + t2 / 30240)) * w2
    return jr, jr_inv


def _upper_block(diagonal: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """(n, 6, 6) [[diagonal, corner], [0, diagonal]]."""
    out = np.zeros((len(diagonal), 6, 6))
    out[:, :3, :3] = out[:, 3:, 3:] = diagonal
    out[:, :3, 3:] = corner
    return out


def _by_angle(omega: np.ndarray, series, pinocchio) -> np.ndarray:
    """(n, 6, 6): ``series(index)`` for the rows of rotation angle below SERIES_BELOW, ``pinocchio(index)``
    (one binding call per row) for the others."""
    small = np.einsum("ni,ni->n", omega, omega) < SERIES_BELOW**2
    if small.all():
        return series(slice(None))
    out = np.empty((len(omega), 6, 6))
    large = np.flatnonzero(~small)
    out[large] = pinocchio(large)
    if small.any():
        out[small] = series(small)
    return out


def jexp6(xi: np.ndarray) -> np.ndarray:
    """(n, 6, 6) right Jacobians of exp6 at twists xi (n, 6): [[Jr, -Jr C(w, Jr^T v)], [0, Jr]] by series."""
    def series(rows):
        jr, _ = _series_so3(xi[rows, 3:])
        return _upper_block(jr, -jr @ _coupling(xi[rows, 3:], np.einsum("nji,nj->ni", jr, xi[rows, :3])))

    return _by_angle(xi[:, 3:], series, lambda rows: [pin.Jexp6(x) for x in xi[rows]])


def jlog6(poses: list[pin.SE3], logs: np.ndarray | None = None) -> np.ndarray:
    """(n, 6, 6) inverse right Jacobians at log6 of each pose (``logs``: those log6, if known):
    [[Jr^-1, C(w, t) Jr^-1], [0, Jr^-1]] by series, with the translation t = Jr^T v from the log (v, w)."""
    logs = np.array([pin.log6(pose).vector for pose in poses]) if logs is None else logs

    def series(rows):
        jr, jr_inv = _series_so3(logs[rows, 3:])
        translation = np.einsum("nji,nj->ni", jr, logs[rows, :3])
        return _upper_block(jr_inv, _coupling(logs[rows, 3:], translation) @ jr_inv)

    return _by_angle(logs[:, 3:], series, lambda rows: [pin.Jlog6(poses[i]) for i in rows])
