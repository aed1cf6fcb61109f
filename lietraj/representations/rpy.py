"""Euler angles: x = (p, theta), theta = (roll, pitch, yaw), R = Rz(yaw) Ry(pitch) Rx(roll).

Difference is plain (x2 - x1); integration is (p + R v_lin h, theta + W(theta) omega h)
with omega the body angular velocity and W = E^-1 where omega = E(theta) theta_dot.
W is singular at pitch +-pi/2 (gimbal lock).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import PlainDifference, Representation, step_array
from .lie import skew


def rpy_matrix(theta: np.ndarray) -> np.ndarray:
    """(..., 3, 3) R = Rz(yaw) Ry(pitch) Rx(roll) of (..., 3) angles."""
    cr, cp, cy = (np.cos(theta[..., i]) for i in range(3))
    sr, sp, sy = (np.sin(theta[..., i]) for i in range(3))
    out = np.empty(theta.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = -sp, cp * sr, cp * cr
    return out


def body_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """(..., 3, 3) E(theta): body angular velocity = E(theta) @ d theta / dt."""
    sr, cr = np.sin(theta[..., 0]), np.cos(theta[..., 0])
    sp, cp = np.sin(theta[..., 1]), np.cos(theta[..., 1])
    out = np.zeros(theta.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 2] = 1.0, -sp
    out[..., 1, 1], out[..., 1, 2] = cr, sr * cp
    out[..., 2, 1], out[..., 2, 2] = -sr, cr * cp
    return out


def euler_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """(..., 3, 3) W(theta) = E(theta)^-1: d theta / dt = W(theta) @ omega."""
    sr, cr = np.sin(theta[..., 0]), np.cos(theta[..., 0])
    tp, cp = np.tan(theta[..., 1]), np.cos(theta[..., 1])
    out = np.zeros(theta.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = 1.0, sr * tp, cr * tp
    out[..., 1, 1], out[..., 1, 2] = cr, -sr
    out[..., 2, 1], out[..., 2, 2] = sr / cp, cr / cp
    return out


class RollPitchYaw(PlainDifference, Representation):
    """Euler angles (p, roll, pitch, yaw): plain difference, W(theta) integration."""

    name = "rpy"
    nx = 6
    ndiff = 6
    diagnostic_worse = {"min_pitch_distance_rad": "min", "max_rate_condition": "max"}

    def diagnostics(self, xs):
        """The smallest distance of a node's pitch to +-pi/2 (gimbal lock), | |pitch mod 2 pi| - pi/2 | with the
        pitch wrapped to (-pi, pi], and the largest condition number of W(theta) (= that of E(theta),
        1 at pitch 0, about 2 / distance near +-pi/2: 20 at 0.1 rad, 100 at 0.02 rad, infinite at the lock)."""
        theta = np.asarray(xs, dtype=float)[:, 3:]
        pitch = np.angle(np.exp(1j * theta[:, 1]))
        return {"min_pitch_distance_rad": float(np.min(np.abs(np.abs(pitch) - np.pi / 2))),
                "max_rate_condition": float(np.max(np.linalg.cond(body_rate_matrix(theta))))}

    def poses(self, xs):
        xs = np.asarray(xs, dtype=float)
        return [pin.SE3(rotation, x[:3].copy()) for rotation, x in zip(rpy_matrix(xs[:, 3:]), xs)]

    def configs(self, xs):
        """Position and the quaternion qz(yaw) qy(pitch) qx(roll), for all rows at once."""
        xs = np.asarray(xs, dtype=float)
        half = xs[:, 3:] / 2
        (cr, cp, cy), (sr, sp, sy) = np.cos(half).T, np.sin(half).T
        quaternion = np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                               cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)
        return np.concatenate([xs[:, :3], quaternion], axis=1)

    def tangent_maps(self, xs):
        xs = np.asarray(xs, dtype=float)
        out = np.zeros((len(xs), 6, 6))
        out[:, :3, :3] = rpy_matrix(xs[:, 3:]).transpose(0, 2, 1)
        out[:, 3:, 3:] = body_rate_matrix(xs[:, 3:])
        return out

    def from_pose(self, pose, previous=None):
        theta = pin.rpy.matrixToRpy(pose.rotation)
        if previous is not None:
            alternate = theta + np.pi * np.array([1.0, 0.0, 1.0])
            alternate[1] = np.pi - theta[1]
            candidates = [c + 2 * np.pi * np.round((previous[3:] - c) / (2 * np.pi)) for c in (theta, alternate)]
            theta = min(candidates, key=lambda c: np.linalg.norm(c - previous[3:]))
        return np.concatenate([pose.translation, theta])

    def integrate_batch(self, xs, twists, h, jacobians=True):
        xs, twists = np.asarray(xs, dtype=float), np.asarray(twists, dtype=float)
        theta = xs[:, 3:]
        rotation, rates = rpy_matrix(theta), euler_rate_matrix(theta)
        h = step_array(h, len(xs))
        lin_step, omega = twists[:, :3] * h[:, 0], twists[:, 3:] * h[:, 0]
        moved = np.concatenate([xs[:, :3] + np.einsum("nij,nj->ni", rotation, lin_step),
                                theta + np.einsum("nij,nj->ni", rates, omega)], axis=1)
        if not jacobians:
            return moved, None, None
        sr, cr = np.sin(theta[:, 0]), np.cos(theta[:, 0])
        sp, cp, tp = np.sin(theta[:, 1]), np.cos(theta[:, 1]), np.tan(theta[:, 1])
        a = sr * omega[:, 1] + cr * omega[:, 2]
        b = cr * omega[:, 1] - sr * omega[:, 2]
        d_rates = np.zeros((len(xs), 3, 3))  # d(W(theta) omega) / d theta
        d_rates[:, 0, 0], d_rates[:, 0, 1] = tp * b, a / cp**2
        d_rates[:, 1, 0] = -a
        d_rates[:, 2, 0], d_rates[:, 2, 1] = b / cp, a * sp / cp**2
        d_dx = np.broadcast_to(np.eye(6), (len(xs), 6, 6)).copy()
        d_dx[:, :3, 3:] = -rotation @ skew(lin_step) @ body_rate_matrix(theta)
        d_dx[:, 3:, 3:] += d_rates
        d_dtwist = np.zeros((len(xs), 6, 6))
        d_dtwist[:, :3, :3] = rotation * h
        d_dtwist[:, 3:, 3:] = rates * h
        return moved, d_dx, d_dtwist
