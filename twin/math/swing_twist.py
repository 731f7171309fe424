"""Swing-twist decomposition: q = swing ⊗ twist, twist about a given axis."""

from __future__ import annotations

import numpy as np

from twin.math.quat import quat_conj, quat_mul, quat_normalize


def swing_twist(q, axis) -> tuple[np.ndarray, np.ndarray]:
    """Split rotations q (..., 4) into swing ⊗ twist, twist about axis (..., 3).

    The twist is the projection of q's vector part on the axis, renormalised;
    when q is a pure 180° swing perpendicular to the axis the twist is identity."""
    q = quat_normalize(q)
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    proj = np.sum(q[..., :3] * axis, axis=-1, keepdims=True) * axis
    twist = np.concatenate([proj, q[..., 3:]], axis=-1)
    twist = quat_normalize(twist)
    swing = quat_mul(q, quat_conj(twist))
    return swing, twist


def twist_angle(q, axis) -> np.ndarray:
    """Signed angle (radians, in (−π, π]) of the rotation q about axis."""
    q = np.asarray(q, dtype=float)
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.sqrt(np.sum(axis * axis, axis=-1, keepdims=True))
    along = np.sum(q[..., :3] * axis, axis=-1)  # atan2 needs no unit q
    angle = 2.0 * np.arctan2(along, q[..., 3])
    return (angle + np.pi) % (2 * np.pi) - np.pi
