import numpy as np
import pytest

from twin.math import (
    DecomposeError,
    compose,
    decompose,
    euler_xyz_from_quat,
    look_at,
    nlerp,
    quat_conj,
    quat_from_axis_angle,
    quat_from_euler_xyz,
    quat_from_matrix,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_axis_angle,
    quat_to_matrix,
    slerp,
    swing_twist,
    twist_angle,
)

rng = np.random.default_rng(1234)


def random_quats(n):
    return quat_normalize(rng.normal(size=(n, 4)))


def same_rotation(a, b, atol=1e-9):
    return np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=atol)


def test_matrix_round_trip_including_near_180_degrees():
    q = random_quats(500)
    near_pi = quat_from_axis_angle(rng.normal(size=(50, 3)), np.pi - rng.uniform(0, 1e-6, 50))
    q = np.concatenate([q, near_pi])
    assert same_rotation(quat_from_matrix(quat_to_matrix(q)), q)


def test_rotate_matches_matrix_and_mul_composes():
    a, b = random_quats(100), random_quats(100)
    v = rng.normal(size=(100, 3))
    ma = quat_to_matrix(a)
    assert np.allclose(quat_rotate(a, v), np.einsum("nij,nj->ni", ma, v))
    ab = quat_mul(a, b)
    assert np.allclose(quat_rotate(ab, v), quat_rotate(a, quat_rotate(b, v)))
    assert np.allclose(quat_rotate(quat_mul(quat_conj(a), a), v), v)


def test_axis_angle_round_trip():
    axis = quat_normalize(np.c_[rng.normal(size=(100, 3)), np.zeros(100)])[:, :3]
    angle = rng.uniform(0, np.pi, 100)
    got_axis, got_angle = quat_to_axis_angle(quat_from_axis_angle(axis, angle))
    assert np.allclose(got_angle, angle)
    assert np.allclose(got_axis, axis)


def test_slerp_endpoints_and_unit_norm():
    q0, q1 = random_quats(200), random_quats(200)
    q1 = np.where(np.sum(q0 * q1, -1, keepdims=True) < 0, -q1, q1)
    assert np.allclose(slerp(q0, q1, 0.0), q0)
    assert np.allclose(slerp(q0, q1, 1.0), q1)
    t = rng.uniform(0, 1, 200)
    assert np.allclose(np.linalg.norm(slerp(q0, q1, t), axis=-1), 1.0)
    assert np.allclose(np.linalg.norm(nlerp(q0, q1, t), axis=-1), 1.0)


def test_slerp_constant_angular_speed_and_nlerp_not():
    q0 = quat_from_axis_angle([0, 0, 1.0], 0.0)
    q1 = quat_from_axis_angle([0, 1.0, 1.0], 2.5)
    t = np.linspace(0, 1, 11)
    path = slerp(q0, q1, t)
    steps = 2 * np.arccos(np.clip(np.abs(np.sum(path[1:] * path[:-1], -1)), 0, 1))
    assert np.allclose(steps, 0.25, atol=1e-9)
    lin = nlerp(q0, q1, t)
    lin_steps = 2 * np.arccos(np.clip(np.abs(np.sum(lin[1:] * lin[:-1], -1)), 0, 1))
    assert lin_steps.max() - lin_steps.min() > 0.01


def test_slerp_takes_the_short_way_across_q_and_minus_q():
    q0 = quat_from_axis_angle([0, 0, 1.0], 0.1)
    q1 = -quat_from_axis_angle([0, 0, 1.0], 0.3)  # same rotation as +q1
    mid = slerp(q0, q1, 0.5)
    assert np.isclose(twist_angle(mid, [0, 0, 1.0]), 0.2)


def test_slerp_small_angle_fallback_is_finite():
    q0 = quat_from_axis_angle([1.0, 0, 0], 0.3)
    q1 = quat_from_axis_angle([1.0, 0, 0], 0.3 + 1e-9)
    out = slerp(q0, q1, 0.5)
    assert np.all(np.isfinite(out)) and np.isclose(np.linalg.norm(out), 1.0)


def test_compose_decompose_round_trip():
    t = rng.normal(size=(300, 3))
    q = random_quats(300)
    s = rng.uniform(0.2, 3.0, size=(300, 3))
    t2, q2, s2 = decompose(compose(t, q, s))
    assert np.allclose(t2, t) and np.allclose(s2, s) and same_rotation(q2, q)


def _trs_reference(t, q, s):
    """T · R · S of one transform, from the quaternion's rotation matrix written out."""
    x, y, z, w = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


def test_compose_and_quat_to_matrix_match_the_formula_for_any_shape_and_out():
    t = rng.normal(size=(7, 5, 3))
    q = random_quats(35).reshape(7, 5, 4)
    s = rng.uniform(0.2, 3.0, size=(7, 5, 3))
    ref = np.array(
        [[_trs_reference(t[i, j], q[i, j], s[i, j]) for j in range(5)] for i in range(7)]
    )
    np.testing.assert_allclose(compose(t, q, s), ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(compose(t, q), compose(t, q, np.ones(3)), rtol=0, atol=0)
    np.testing.assert_allclose(quat_to_matrix(q), ref[..., :3, :3] / s[..., None, :], atol=1e-15)
    # into views that are not contiguous, whatever they held before
    wide = np.full((7, 5, 6, 6), np.nan)
    compose(t, q, s, out=wide[..., 1:5, 2:6])
    np.testing.assert_allclose(wide[..., 1:5, 2:6], ref, rtol=0, atol=1e-15)
    assert np.isnan(wide[..., 0, :]).all() and np.isnan(wide[..., :, :2]).all()
    quat_to_matrix(q, out=wide[..., :3, :3])
    np.testing.assert_allclose(wide[..., :3, :3], quat_to_matrix(q), rtol=0, atol=0)
    # one quaternion for many translations, and a single transform
    np.testing.assert_allclose(compose(t, q[0, 0]), compose(t, np.broadcast_to(q[0, 0], q.shape)))
    np.testing.assert_allclose(compose(t[0, 0], q[0, 0], s[0, 0]), ref[0, 0], atol=1e-15)


def test_decompose_rejects_shear_and_mirror():
    shear = np.eye(4)
    shear[0, 1] = 0.5
    with pytest.raises(DecomposeError, match="shear"):
        decompose(shear)
    mirror = np.diag([1.0, -1.0, 1.0, 1.0])
    with pytest.raises(DecomposeError, match="negative determinant"):
        decompose(mirror)


def test_swing_twist_recovers_known_angle_under_swing():
    axis = np.array([0.0, 1.0, 0.0])
    twist_true = rng.uniform(-3.0, 3.0, 100)
    twist_q = quat_from_axis_angle(axis, twist_true)
    swing_axis = np.c_[rng.normal(size=100), np.zeros(100), rng.normal(size=100)]  # ⟂ axis
    swing_q = quat_from_axis_angle(swing_axis, rng.uniform(-1.2, 1.2, 100))
    q = quat_mul(swing_q, twist_q)
    assert np.allclose(twist_angle(q, axis), twist_true, atol=1e-9)
    swing, twist = swing_twist(q, axis)
    assert same_rotation(twist, twist_q)
    assert same_rotation(quat_mul(swing, twist), q)
    assert np.allclose(np.sum(swing[:, :3] * axis, -1), 0.0, atol=1e-9)  # swing has no twist


def test_euler_helpers_round_trip_away_from_gimbal_lock():
    angles = rng.uniform(-1.2, 1.2, size=(100, 3))
    assert np.allclose(euler_xyz_from_quat(quat_from_euler_xyz(angles)), angles)


def test_look_at_maps_target_onto_minus_z():
    view = look_at([1.0, 2.0, 3.0], [0.0, 0.5, 0.0])
    p = view @ np.array([0.0, 0.5, 0.0, 1.0])
    assert np.allclose(p[:2], 0.0) and p[2] < 0
    with pytest.raises(ValueError):
        look_at([0, 1.0, 0], [0, 0, 0], up=[0, 1.0, 0])
