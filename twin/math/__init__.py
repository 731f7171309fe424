"""Vectorised rotation and transform maths. Quaternions are (x, y, z, w)."""

from twin.math.euler import euler_xyz_from_quat, quat_from_euler_xyz
from twin.math.projection import look_at, orthographic, perspective
from twin.math.quat import (
    nlerp,
    quat_conj,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_identity,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_axis_angle,
    quat_to_matrix,
    slerp,
)
from twin.math.swing_twist import swing_twist, twist_angle
from twin.math.transform import DecomposeError, compose, decompose, invert_rigid

__all__ = [
    "DecomposeError",
    "compose",
    "decompose",
    "euler_xyz_from_quat",
    "invert_rigid",
    "look_at",
    "nlerp",
    "orthographic",
    "perspective",
    "quat_conj",
    "quat_from_axis_angle",
    "quat_from_euler_xyz",
    "quat_from_matrix",
    "quat_identity",
    "quat_mul",
    "quat_normalize",
    "quat_rotate",
    "quat_to_axis_angle",
    "quat_to_matrix",
    "slerp",
    "swing_twist",
    "twist_angle",
]
