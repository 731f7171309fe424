"""Animation sampling: vectorised sampler vs the thesis's per-bone loop."""

from __future__ import annotations

import math

import numpy as np

from twin.animation import Clip, ClipSampler, JointType, Skeleton, Track
from twin.bench import median_us
from twin.math import compose, quat_normalize


def chain_skeleton(joints: int) -> Skeleton:
    parents = np.arange(joints) - 1
    rest_t = np.tile([0.0, 0.05, 0.0], (joints, 1))
    return Skeleton(
        [f"j{i}" for i in range(joints)],
        parents,
        rest_t,
        np.tile([0.0, 0.0, 0.0, 1.0], (joints, 1)),
        np.ones((joints, 3)),
        np.tile(np.eye(4), (joints, 1, 1)),
        [JointType.REVOLUTE] * joints,
        np.tile([0.0, 0.0, 1.0], (joints, 1)),
    )


def random_clip(skeleton: Skeleton, keys: int, seed: int = 0) -> Clip:
    rng = np.random.default_rng(seed)
    tracks = {}
    for name in skeleton.joint_names:
        times = np.sort(rng.uniform(0, 4, keys))
        times[0] = 0.0
        times[-1] = 4.0
        rot = quat_normalize(rng.normal(size=(keys, 4)))
        tracks[name] = Track(times, rotations=rot, translations=np.tile([0, 0.05, 0], (keys, 1)))
    return Clip("bench", tracks)


# The thesis's way, kept here as the reference (its Listings 8-11): per bone and
# frame, each keyframe's 4×4 matrix is split into translation, scale and Euler
# angles (in degrees), the angles become quaternions, which are slerped, and the
# bone matrix is rebuilt, all in a Python loop over small numpy arrays.


def _scale_of(m):
    a = m[:3, :3].T @ m[:3, :3]
    return np.array([np.sqrt(a[0, 0]), np.sqrt(a[1, 1]), np.sqrt(a[2, 2])])


def _euler_degrees(m):
    sc = _scale_of(m)
    r = (m.copy() @ np.diag([1 / sc[0], 1 / sc[1], 1 / sc[2], 1.0]))[:3, :3]
    if r[2, 0] not in (-1.0, 1.0):
        y = -np.arcsin(r[2, 0])
        x = np.arctan2(r[2, 1] / np.cos(y), r[2, 2] / np.cos(y))
        z = np.arctan2(r[1, 0] / np.cos(y), r[0, 0] / np.cos(y))
    else:
        z = 0.0
        if r[2, 0] == -1.0:
            y = np.pi / 2
            x = z + np.arctan2(r[0, 1], r[0, 2])
        else:
            y = -np.pi / 2
            x = -z + np.arctan2(-r[0, 1], -r[0, 2])
    return np.array([x, y, z]) * 180 / np.pi


def _quat_from_euler(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def _slerp_one(q1, q2, t):
    dot = float(np.dot(q1, q2))
    if dot < 0:
        q2, dot = -q2, -dot
    if dot > 0.9995:
        r = q1 + t * (q2 - q1)
        return r / np.linalg.norm(r)
    theta = np.arccos(dot)
    perp = (q2 - q1 * dot) / np.linalg.norm(q2 - q1 * dot)
    return q1 * np.cos(theta * t) + perp * np.sin(theta * t)


def _matrix_of_quat(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def naive_sample(key_matrices, key_times, times):
    """key_matrices[j][k]: 4×4 local matrix of joint j at key k. Returns (N·J) 4×4s."""
    out = []
    for t in times:
        for mats, kt in zip(key_matrices, key_times, strict=True):
            i = 0
            while i + 1 < len(kt) - 1 and kt[i + 1] <= t:
                i += 1
            alpha = min(max((t - kt[i]) / abs(kt[i + 1] - kt[i]), 0.0), 1.0)
            k1, k2 = mats[i], mats[i + 1]
            r1, r2 = _euler_degrees(k1), _euler_degrees(k2)
            q1 = _quat_from_euler(*np.radians(r1))
            q2 = _quat_from_euler(*np.radians(r2))
            q1, q2 = q1 / np.linalg.norm(q1), q2 / np.linalg.norm(q2)
            rl = _slerp_one(q1, q2, alpha)
            sl = _scale_of(k1) + alpha * (_scale_of(k2) - _scale_of(k1))
            m = np.eye(4)
            m[:3, :3] = np.diag(sl) @ _matrix_of_quat(rl)
            m[:3, 3] = k1[:3, 3] + alpha * (k2[:3, 3] - k1[:3, 3])
            out.append(m)
    return out


def run(quick: bool = False) -> dict[str, float]:
    repeat = 10 if quick else 50
    sk64 = chain_skeleton(64)
    s64 = ClipSampler(random_clip(sk64, 8), sk64)
    sample_64 = median_us(lambda: s64.sample(1.234), repeat=repeat * 4)

    sk6 = chain_skeleton(6)
    clip6 = random_clip(sk6, 8, seed=1)
    s6 = ClipSampler(clip6, sk6)
    times = np.random.default_rng(2).uniform(0, 4, 1000)

    def vectorised(ts, pose=None, out=None):
        return sk6.local_matrices(s6.sample_many(ts, out=pose), out=out)

    # a frame's work: outputs allocated once, as a player group or a renderer keeps them
    pose, mats = sk6.rest_pose(len(times)), np.zeros((len(times), 6, 4, 4))
    vec = median_us(lambda: vectorised(times, pose, mats), repeat=repeat)

    tracks = [clip6.tracks[n] for n in sk6.joint_names]
    key_mats = [compose(t.translations, t.rotations, np.ones((len(t.times), 3))) for t in tracks]
    key_times = [t.times.tolist() for t in tracks]
    tlist = times.tolist()
    naive = median_us(lambda: naive_sample(key_mats, key_times, tlist), repeat=3, warmup=1)
    # the reference does the same work: it gives the same bone matrices
    ref = np.array(naive_sample(key_mats, key_times, tlist[:50])).reshape(50, 6, 4, 4)
    if not np.allclose(ref, vectorised(times[:50]), atol=1e-6):
        raise AssertionError("naive reference disagrees with the vectorised sampler")
    return {
        "anim.sample_64_joints_us": sample_64,
        "anim.sample_1000x6_us": vec,
        "anim.naive_1000x6_us": naive,
        "anim.speedup_vs_naive": naive / vec,
    }
