"""Pose ⇄ ticks: twist about the joint axis relative to rest, slides × ratio, inverse."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.hardware.kit import omx_skeleton, with_joints
from twin.hardware.config import load_config
from twin.hardware.drive.joint_map import JointMap
from twin.math import quat_from_axis_angle, quat_mul


def _map(**joint_changes):
    config = load_config()
    if joint_changes:
        config = with_joints(config, **joint_changes)
    return JointMap(omx_skeleton(), config)


def test_revolute_value_is_the_twist_relative_to_rest_ignoring_swing():
    jm = _map()
    sk = jm.skeleton
    pose = sk.rest_pose()
    elbow = sk.index("elbow")  # rest rotation is 20° about +Z, not identity
    twist = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), math.radians(30.0))
    swing = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(25.0))
    pose.rotations[elbow] = quat_mul(sk.rest_rotations[elbow], quat_mul(swing, twist))
    pose.rotations[sk.index("base_yaw")] = quat_from_axis_angle(
        np.array([0.0, 1.0, 0.0]), math.radians(-45.0)
    )
    values = np.degrees(jm.joint_values(pose))
    np.testing.assert_allclose(values[:4], [-45.0, 0.0, 30.0, 0.0], atol=1e-9)
    ticks = jm.target_ticks(pose)
    np.testing.assert_allclose(ticks[:4], [2048 - 512, 2048, 2048 + 4096 * 30 / 360, 2048])


def test_prismatic_value_is_slide_along_axis_times_ratio():
    jm = _map()
    sk = jm.skeleton
    pose = sk.rest_pose()
    g = sk.index("gripper")
    pose.translations[g] += [0.003, 0.0, 0.01]  # 10 mm along +Z (the axis), 3 mm across
    np.testing.assert_allclose(jm.joint_values(pose)[4], 0.01)
    # 0.01 m × 3819.718634 °/m (1 rad per 0.015 m) = 38.197° = 434.60 ticks
    np.testing.assert_allclose(jm.target_ticks(pose)[4], 2048 + 4096 * 38.19718634 / 360)


def test_direction_and_zero_offset():
    jm = _map(direction=-1, zero_offset_ticks=2000)
    pose = jm.pose_from_values(np.radians([10.0, 20.0, -30.0, 40.0, 0.0]))
    expected = 2000 - np.array([10.0, 20.0, -30.0, 40.0]) * 4096 / 360
    np.testing.assert_allclose(jm.target_ticks(pose)[:4], expected)


def test_goal_ticks_clamp_to_the_limits():
    jm = _map()
    pose = jm.pose_from_values(np.radians([0.0, -120.0, 100.0, 0.0, 0.0]))
    goals = jm.goal_ticks(pose)
    a = jm.arrays
    assert goals[2] == a.tick_hi[2] and goals[1] == a.tick_lo[1]


def test_inverse_poses_the_rig_and_mimic_follows():
    jm = _map()
    sk = jm.skeleton
    ticks = np.array([2048 + 512, 2048 - 256, 2048 + 100, 2048 - 100, 2048 + 170])
    pose = jm.pose_from_ticks(ticks)
    values = sk.joint_values(pose)
    np.testing.assert_allclose(np.degrees(values[1:5]), [45.0, -22.5, 100 * 360 / 4096, -8.7890625])
    slide = 170 * 360 / 4096 / 3819.718634  # metres
    np.testing.assert_allclose(values[5], slide)
    np.testing.assert_allclose(values[6], -slide)  # gripper_mirror mimics × -1
    np.testing.assert_allclose(jm.target_ticks(pose), ticks, atol=1e-9)


rot = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(rot, rot, rot, rot, st.floats(-0.05, 0.05)), min_size=1, max_size=4),
    st.floats(-1.0, 1.0),
)
def test_fast_path_equals_swing_twist(values, swing_angle):
    """The bus loop's precomputed form agrees with Skeleton.joint_values (swing-twist)."""
    jm = _map()
    sk = jm.skeleton
    v = np.array(values)
    pose = jm.pose_from_values(v)
    swing = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), swing_angle)
    pose.rotations[:, 2] = quat_mul(pose.rotations[:, 2], swing)  # add a swing to the shoulder
    pose.rotations[:, 3] *= -1.0  # the same rotation, the other quaternion sign
    np.testing.assert_allclose(jm.fast_joint_values(pose), jm.joint_values(pose), atol=1e-9)
    # angles within ±3 rad come back as given; the swing does not leak into the twist
    np.testing.assert_allclose(jm.joint_values(pose), v, atol=1e-9)
    assert sk.joint_count == 7
