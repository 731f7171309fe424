"""Euler angles, for the GUI only: never in the animation hot path (gimbal lock)."""

from __future__ import annotations

import numpy as np

from twin.math.quat import quat_from_axis_angle, quat_mul, quat_to_matrix


def quat_from_euler_xyz(angles) -> np.ndarray:
    """Intrinsic X then Y then Z (R = Rx · Ry · Rz), radians (..., 3)."""
    a = np.asarray(angles, dtype=float)
    qx = quat_from_axis_angle([1.0, 0, 0], a[..., 0])
    qy = quat_from_axis_angle([0, 1.0, 0], a[..., 1])
    qz = quat_from_axis_angle([0, 0, 1.0], a[..., 2])
    return quat_mul(quat_mul(qx, qy), qz)


def euler_xyz_from_quat(q) -> np.ndarray:
    """Inverse of quat_from_euler_xyz; at ±90° about Y the X and Z angles merge."""
    m = quat_to_matrix(q)
    y = np.arcsin(np.clip(m[..., 0, 2], -1.0, 1.0))
    x = np.arctan2(-m[..., 1, 2], m[..., 2, 2])
    z = np.arctan2(-m[..., 0, 1], m[..., 0, 0])
    return np.stack([x, y, z], axis=-1)
