"""Euler angles: x = (p, theta), theta = (roll, pitch, yaw), R = Rz(yaw) Ry(pitch) Rx(roll).

Difference is plain (x2 - x1); integration is (p + R v_lin h, theta + W(theta) omega h)
with omega the body angular velocity and W = E^-1 where omega = E(theta) theta_dot.
W is singular at pitch +-pi/2 (gimbal lock).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .base import Representation
from .lie import skew


def body_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """(3, 3) E(theta): body angular velocity = E(theta) @ d theta / dt."""
    roll, pitch = theta[0], theta[1]
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def euler_rate_matrix(theta: np.ndarray) -> np.ndarray:
    """(3, 3) W(theta) = E(theta)^-1: d theta / dt = W(theta) @ omega."""
    roll, pitch = theta[0], theta[1]
    sr, cr, tp, cp = np.sin(roll), np.cos(roll), np.tan(pitch), np.cos(pitch)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


class RollPitchYaw(Representation):
    """Euler angles (p, roll, pitch, yaw): plain difference, W(theta) integration."""

    name = "rpy"
    nx = 6
    ndiff = 6

    def pose(self, x):
        return pin.SE3(pin.rpy.rpyToMatrix(x[3:]), np.asarray(x[:3], dtype=float))

    def tangent_map(self, x):
        out = np.zeros((6, 6))
        out[:3, :3] = pin.rpy.rpyToMatrix(x[3:]).T
        out[3:, 3:] = body_rate_matrix(x[3:])
        return out

    def from_pose(self, pose, previous=None):
        theta = pin.rpy.matrixToRpy(pose.rotation)
        if previous is not None:
            alternate = theta + np.pi * np.array([1.0, 0.0, 1.0])
            alternate[1] = np.pi - theta[1]
            candidates = [c + 2 * np.pi * np.round((previous[3:] - c) / (2 * np.pi)) for c in (theta, alternate)]
            theta = min(candidates, key=lambda c: np.linalg.norm(c - previous[3:]))
        return np.concatenate([pose.translation, theta])

    def integrate(self, x, twist, h, jacobians=True):
        theta = x[3:]
        rotation = pin.rpy.rpyToMatrix(theta)
        lin_step, omega = twist[:3] * h, twist[3:] * h
        rates = euler_rate_matrix(theta)
        moved = np.concatenate([x[:3] + rotation @ lin_step, theta + rates @ omega])
        if not jacobians:
            return moved, None, None
        roll, pitch = theta[0], theta[1]
        sr, cr, cp, tp = np.sin(roll), np.cos(roll), np.cos(pitch), np.tan(pitch)
        a = sr * omega[1] + cr * omega[2]
        b = cr * omega[1] - sr * omega[2]
        d_rates = np.array([[tp * b, a / cp**2, 0.0], [-a, 0.0, 0.0], [b / cp, a * np.sin(pitch) / cp**2, 0.0]])
        d_dx = np.eye(6)
        d_dx[:3, 3:] = -rotation @ skew(lin_step) @ body_rate_matrix(theta)
        d_dx[3:, 3:] += d_rates
        d_dtwist = np.zeros((6, 6))
        d_dtwist[:3, :3] = rotation * h
        d_dtwist[3:, 3:] = rates * h
        return moved, d_dx, d_dtwist

    def difference(self, x1, x2, jacobians=True):
        value = np.asarray(x2 - x1, dtype=float)
        return (value, -np.eye(6), np.eye(6)) if jacobians else (value, None, None)
