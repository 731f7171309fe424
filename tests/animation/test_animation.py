import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twin.animation import AnimationPlayer, Clip, ClipError, ClipSampler, Track, clip_time
from twin.animation.player import LOOP_MODES, clip_times
from twin.animation.skeleton import Pose, SkeletonError
from twin.ecs import World
from twin.math import quat_from_axis_angle, twist_angle
from twin.scene import AnimationSystem, Rig


def value_clip(interpolation="slerp"):
    return Clip(
        "test",
        {
            "shoulder": Track([0.0, 1.0, 3.0], values=np.radians([0, 60, -30]), value_kind="angle"),
            "elbow": Track([0.0], values=[0.4], value_kind="angle"),  # constant track
            "finger": Track([0.5, 1.5], values=[0.0, 0.01], value_kind="position"),
        },
        interpolation,
    )


def test_sampling_at_and_between_keyframes(arm_skeleton):
    sk = arm_skeleton
    s = ClipSampler(value_clip(), sk)
    v = sk.joint_values(s.sample_many([0.0, 0.5, 1.0, 2.0, 3.0]))
    assert np.allclose(np.degrees(v[:, sk.index("shoulder")]), [0, 30, 60, 15, -30])
    assert np.allclose(v[:, sk.index("elbow")], 0.4)
    assert np.allclose(v[:, sk.index("finger")], [0, 0, 0.005, 0.01, 0.01])
    assert np.allclose(v[:, sk.index("yaw")], 0.0)  # no track: rest


def test_sampling_clamps_outside_the_clip(arm_skeleton):
    s = ClipSampler(value_clip(), arm_skeleton)
    v = arm_skeleton.joint_values(s.sample_many([-5.0, 99.0]))
    assert np.allclose(np.degrees(v[:, 2]), [0, -30])


def test_mimic_joint_follows_its_source(arm_skeleton):
    sk = arm_skeleton
    v = sk.joint_values(ClipSampler(value_clip(), sk).sample(1.0))
    assert np.isclose(v[sk.index("finger_mirror")], -v[sk.index("finger")])
    assert v[sk.index("finger")] > 0


def test_step_and_lerp_interpolation(arm_skeleton):
    sk = arm_skeleton
    step = ClipSampler(value_clip("step"), sk)
    assert np.isclose(np.degrees(sk.joint_values(step.sample(0.99))[2]), 0.0)
    assert np.isclose(np.degrees(sk.joint_values(step.sample(1.0))[2]), 60.0)
    # lerp (normalised) runs at uneven angular speed, slerp at constant speed
    q = quat_from_axis_angle([0, 0, 1.0], np.radians([0, 170]))
    for interp, uniform in (("slerp", True), ("lerp", False)):
        clip = Clip("r", {"shoulder": Track([0, 1.0], rotations=q)}, interp)
        t = np.linspace(0, 1, 11)
        ang = twist_angle(ClipSampler(clip, sk).sample_many(t).rotations[:, 2], [0, 0, 1])
        assert np.allclose(np.diff(ang), np.radians(17), atol=1e-6) == uniform


def test_many_instances_in_one_call_match_single_samples(arm_skeleton):
    s = ClipSampler(value_clip(), arm_skeleton)
    times = np.random.default_rng(0).uniform(0, 3, 40)
    many = s.sample_many(times)
    for i in (0, 17, 39):
        one = s.sample(times[i])
        assert np.allclose(many.rotations[i], one.rotations)
        assert np.allclose(many.translations[i], one.translations)


def test_clip_with_unknown_joint_names_the_joint(arm_skeleton):
    clip = Clip("x", {"wrist": Track([0.0], values=[0.0], value_kind="angle")})
    with pytest.raises(ClipError, match="wrist"):
        ClipSampler(clip, arm_skeleton)
    with pytest.raises(SkeletonError, match="valid joints: base, yaw"):
        arm_skeleton.index("nope")


def test_bad_tracks_are_refused():
    with pytest.raises(ClipError, match="strictly increasing"):
        Track([0.0, 0.0], values=[0, 1], value_kind="angle")
    with pytest.raises(ClipError, match="NaN"):
        Track([0.0, 1.0], translations=[[0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(ClipError, match="at least one"):
        Track([])


def test_loop_modes():
    assert clip_time(5.0, 2.0, "once") == 2.0
    assert np.isclose(clip_time(5.0, 2.0, "repeat"), 1.0)
    # ping-pong is symmetric about each turn
    for d in (0.1, 0.7, 1.3):
        assert np.isclose(clip_time(2.0 - d, 2.0, "pingpong"), clip_time(2.0 + d, 2.0, "pingpong"))
        assert np.isclose(clip_time(4.0 - d, 2.0, "pingpong"), clip_time(4.0 + d, 2.0, "pingpong"))
    assert np.isclose(clip_time(3.5, 2.0, "pingpong"), 0.5)


def test_clip_time_is_clip_times_of_one_playhead():
    rng = np.random.default_rng(5)
    playheads = np.concatenate([rng.uniform(-50, 50, 300), [0.0, -0.0, 2.0, 4.0, -2.0, 1e9]])
    for duration in (2.0, 0.7, 8.0, 0.0):
        for loop in LOOP_MODES:
            many = clip_times(playheads, duration, [LOOP_MODES.index(loop)] * len(playheads))
            one = [clip_time(p, duration, loop) for p in playheads]
            assert np.array_equal(one, many), (duration, loop)
    with pytest.raises(ClipError, match="unknown loop mode 'bounce'"):
        clip_time(1.0, 0.0, "bounce")


def _world(arm_skeleton, clip, **player):
    w = World()
    w.add_system(AnimationSystem())
    e = w.create_entity("arm")
    rig = w.add(e, Rig(arm_skeleton))
    p = w.add(e, AnimationPlayer(clip, **player))
    return w, rig, p


def test_once_clamps_and_stops_at_the_end(arm_skeleton):
    w, rig, p = _world(arm_skeleton, value_clip(), loop="once")
    for _ in range(40):
        w.update(0.1)
    assert not p.playing and p.time == 3.0
    assert np.isclose(np.degrees(arm_skeleton.joint_values(rig.pose)[2]), -30)
    p.play()
    assert p.playing and p.time == 0.0


def test_speed_two_halves_the_duration(arm_skeleton):
    w, rig, p = _world(arm_skeleton, value_clip(), loop="once", speed=2.0)
    steps = 0
    while p.playing:
        w.update(0.01)
        steps += 1
    assert steps == 150  # 3 s clip at speed 2 = 1.5 s of wall clock


def test_frame_rate_does_not_change_the_pose_at_a_time(arm_skeleton):
    poses = []
    for fps in (30, 240):
        w, rig, p = _world(arm_skeleton, value_clip(), loop="repeat")
        for _ in range(int(round(2.5 * fps))):
            w.update(1.0 / fps)
        assert np.isclose(w.time, 2.5)
        poses.append(rig.pose.rotations.copy())
    assert np.allclose(poses[0], poses[1], atol=1e-9)


def test_pause_seek_and_toggle(arm_skeleton):
    w, rig, p = _world(arm_skeleton, value_clip())
    p.pause()
    w.update(1.0)
    assert p.time == 0.0
    p.seek(1.0)
    w.update(0.0)
    assert np.isclose(np.degrees(arm_skeleton.joint_values(rig.pose)[2]), 60)
    p.toggle()
    w.update(0.5)
    assert np.isclose(p.time, 1.5)


def test_editing_keyframes_changes_playback(arm_skeleton):
    sk = arm_skeleton
    clip = value_clip()
    w, rig, p = _world(sk, clip)
    p.pause()
    # add from a pose
    pose = sk.pose_from_values(np.radians([0, 10, 20, 5, 0, 0]))
    clip.insert_keyframe(2.0, pose, sk)
    p.seek(2.0)
    w.update(0.0)
    assert np.allclose(np.degrees(sk.joint_values(rig.pose)[1:4]), [0, 20, 5])
    assert list(clip.keyframe_times()) == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]
    # change one joint's key
    clip.set_key("shoulder", 2.0, value=np.radians(45))
    w.update(0.0)
    assert np.isclose(np.degrees(sk.joint_values(rig.pose)[2]), 45)
    # move it
    clip.move_keyframe(2.0, 2.5)
    p.seek(2.5)
    w.update(0.0)
    assert np.isclose(np.degrees(sk.joint_values(rig.pose)[2]), 45)
    with pytest.raises(ClipError, match="already has a keyframe"):
        clip.move_keyframe(2.5, 3.0)
    # delete it: between 1.0 (60°) and 3.0 (−30°) again
    clip.delete_keyframe(2.5)
    w.update(0.0)
    assert np.isclose(np.degrees(sk.joint_values(rig.pose)[2]), -30 + 90 * 0.5 / 2)


def test_world_matrices_follow_joint_values(arm_skeleton):
    sk = arm_skeleton
    pose = sk.pose_from_values([0, np.pi / 2, 0, 0, 0.01, 0])
    world = sk.world_matrices(pose)
    # yaw 90° about +Y turns the elbow's +X offset (0.02) onto −Z
    assert np.allclose(world[3][:3, 3], [0, 0.05 + 0.03 + 0.13, -0.02])
    # finger slides +Z locally (now +X... rotated by yaw: +Z → +X)
    assert np.allclose(world[4][:3, 3] - world[5][:3, 3], [0.02, 0, 0])
    many = sk.world_matrices(sk.rest_pose(3))
    assert many.shape == (3, 6, 4, 4)


@pytest.mark.parametrize(
    "parents",
    [
        [-1, 0, 1, 2, 3],  # a chain: one joint a level
        [-1, 0, 0, 1, 2, 2],  # siblings side by side
        [-1, 0, 1, 0, 3, 1, -1, 6],  # a level's joints apart, and a second root
    ],
)
def test_world_matrices_match_a_joint_by_joint_walk(parents):
    from twin.animation import Skeleton
    from twin.math import compose

    rng = np.random.default_rng(len(parents))
    n = len(parents)
    sk = Skeleton(
        [f"j{i}" for i in range(n)],
        parents,
        rng.normal(size=(n, 3)),
        quat_from_axis_angle(rng.normal(size=(n, 3)), rng.uniform(-3, 3, n)),
        np.ones((n, 3)),
        np.tile(np.eye(4), (n, 1, 1)),
    )
    pose = sk.rest_pose(4)
    pose.rotations[:] = quat_from_axis_angle(rng.normal(size=(4, n, 3)), rng.uniform(-3, 3, (4, n)))
    root = compose(rng.normal(size=(4, 1, 3)), quat_from_axis_angle([0, 1.0, 0], [[0.3]] * 4))
    local = compose(pose.translations, pose.rotations)
    want = np.empty_like(local)
    for j, p in enumerate(parents):
        want[:, j] = root[:, 0] @ local[:, j] if p < 0 else want[:, p] @ local[:, j]
    out = np.full((4, n, 4, 4), np.nan)
    np.testing.assert_allclose(sk.world_matrices(pose, root=root, out=out), want, atol=1e-12)
    np.testing.assert_allclose(out, want, atol=1e-12)
    one = Pose(pose.translations[2], pose.rotations[2], pose.scales[2])
    np.testing.assert_allclose(sk.world_matrices(one, root=root[2, 0]), want[2], atol=1e-12)


@pytest.mark.parametrize("lead", [(), (3,), (40,), (5, 8)])
def test_skinning_matrices_are_world_times_inverse_bind(arm_skeleton, lead):
    from dataclasses import replace

    from twin.math import compose

    rng = np.random.default_rng(sum(lead))
    n = arm_skeleton.joint_count
    q = quat_from_axis_angle(rng.normal(size=(n, 3)), rng.uniform(-3, 3, n))
    sk = replace(arm_skeleton, inverse_bind=compose(rng.normal(size=(n, 3)), q, [2.0, 1, 0.5]))
    world = rng.normal(size=lead + (n, 4, 4))
    want = np.einsum("...jab,jbc->...jac", world, sk.inverse_bind)
    np.testing.assert_allclose(sk.skinning_matrices(world), want, rtol=0, atol=1e-12)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    keys=st.lists(st.tuples(st.floats(0.01, 2.0), st.floats(-85, 85)), min_size=1, max_size=8),
    times=st.lists(st.floats(-1.0, 20.0), min_size=1, max_size=20),
    interpolation=st.sampled_from(["slerp", "lerp", "step"]),
)
def test_sampled_angles_stay_between_their_keys(arm_skeleton, keys, times, interpolation):
    """Interpolating one joint never overshoots its neighbouring keyframes (keys less
    than 180° apart: rotations take the short way, so wider ones go round the back)."""
    gaps, angles = zip(*keys, strict=True)
    key_times = np.cumsum(gaps)
    clip = Clip(
        "p",
        {"shoulder": Track(key_times, values=np.radians(angles), value_kind="angle")},
        interpolation,
    )
    pose = ClipSampler(clip, arm_skeleton).sample_many(times)
    assert np.allclose(np.linalg.norm(pose.rotations, axis=-1), 1.0)
    got = np.degrees(arm_skeleton.joint_values(pose)[:, arm_skeleton.index("shoulder")])
    t = np.clip(times, key_times[0], key_times[-1])
    i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, len(keys) - 1)
    j = np.minimum(i + 1, len(keys) - 1)
    lo = np.minimum(np.array(angles)[i], np.array(angles)[j]) - 1e-6
    hi = np.maximum(np.array(angles)[i], np.array(angles)[j]) + 1e-6
    assert np.all((got >= lo) & (got <= hi))


def test_failed_edits_leave_the_clip_unchanged():
    clip = Clip(
        "e",
        {
            "a": Track([0.0, 1.0], values=[0, 1], value_kind="angle"),
            "b": Track([1.0], values=[2], value_kind="angle"),
            "c": Track([0.0, 1.0, 2.0], values=[0, 1, 2], value_kind="angle"),
        },
    )
    before = {n: t.times.copy() for n, t in clip.tracks.items()}
    with pytest.raises(ClipError, match="only keyframe of track 'b'"):
        clip.delete_keyframe(1.0)
    with pytest.raises(ClipError, match="track 'c' already has a keyframe at 2"):
        clip.move_keyframe(1.0, 2.0)
    assert {n: list(t.times) for n, t in clip.tracks.items()} == {
        n: list(t) for n, t in before.items()
    }


def test_equal_and_nearly_equal_keys_sample_exactly(arm_skeleton):
    q = quat_from_axis_angle([0, 0, 1.0], np.array([0.3, 0.3, 0.3 + 1e-7]))
    clip = Clip("eq", {"shoulder": Track([0.0, 1.0, 2.0], rotations=q)})
    got = ClipSampler(clip, arm_skeleton).sample_many([0.5, 1.0, 1.5, 2.0]).rotations[:, 2]
    assert np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-12)
    assert np.allclose(twist_angle(got, [0, 0, 1]), [0.3, 0.3, 0.3 + 0.5e-7, 0.3 + 1e-7])


def _mimic_reference(clip, sk, times):
    """Sampled without the mimic, then the mimic applied to the pose (the definition)."""
    from dataclasses import replace

    pose = ClipSampler(clip, replace(sk, mimic={})).sample_many(times)
    sk.apply_mimic(pose)
    return pose


@pytest.mark.parametrize("interpolation", ["slerp", "lerp", "step"])
@pytest.mark.parametrize("kind", ["prismatic", "revolute"])
@pytest.mark.parametrize("mul", [-1.0, 0.5, 2.0])
@pytest.mark.parametrize("offset", [0.0, 0.004])
def test_mimic_tracks_built_into_the_sampler_match_the_mimic_rule(
    arm_skeleton, interpolation, kind, mul, offset
):
    from dataclasses import replace

    types = list(arm_skeleton.joint_types)
    types[4] = types[5] = kind
    sk = replace(arm_skeleton, joint_types=types, mimic={5: (4, mul)}, mimic_offset={5: offset})
    rng = np.random.default_rng(7)
    keys = np.cumsum(rng.uniform(0.1, 0.6, 6))
    values = rng.uniform(-1.2, 1.2, 6) if kind == "revolute" else rng.uniform(0, 0.02, 6)
    value_kind = "angle" if kind == "revolute" else "position"
    clip = Clip(
        "m",
        {
            "finger": Track(keys, values=values, value_kind=value_kind),
            "finger_mirror": Track([0.0], values=[0.3], value_kind=value_kind),  # overridden
            "elbow": Track(keys, values=values[::-1], value_kind="angle"),
        },
        interpolation,
    )
    times = np.concatenate([[-1.0, 0.0], rng.uniform(0, keys[-1] + 0.5, 200), keys])
    got = ClipSampler(clip, sk).sample_many(times)
    ref = _mimic_reference(clip, sk, times)
    np.testing.assert_allclose(got.rotations, ref.rotations, atol=1e-12)
    np.testing.assert_allclose(got.translations, ref.translations, atol=1e-12)
    v = sk.joint_values(got)
    np.testing.assert_allclose(v[:, 5], mul * v[:, 4] + offset, atol=1e-9)


def test_mimic_of_the_bundled_arm_needs_no_pass_after_sampling():
    from twin.animation.clipfile import load_clip
    from twin.assets import load_model

    sk = load_model(None).skeleton
    clip = load_clip()
    sampler = ClipSampler(clip, sk)
    assert sk.mimic and not sampler._runtime_mimic
    times = np.linspace(-0.5, clip.duration + 0.5, 301)
    ref = _mimic_reference(clip, sk, times)
    got = sampler.sample_many(times)
    np.testing.assert_allclose(got.translations, ref.translations, atol=1e-12)
    np.testing.assert_allclose(got.rotations, ref.rotations, atol=1e-12)


def test_sampling_into_a_reused_pose_matches_a_fresh_one(arm_skeleton):
    s = ClipSampler(value_clip(), arm_skeleton)
    out = arm_skeleton.rest_pose(50)
    rng = np.random.default_rng(3)
    for _ in range(3):
        times = rng.uniform(-1, 4, 50)
        s.sample_many(times, out=out)
        fresh = s.sample_many(times)
        np.testing.assert_array_equal(out.rotations, fresh.rotations)
        np.testing.assert_array_equal(out.translations, fresh.translations)
        np.testing.assert_array_equal(out.scales, fresh.scales)


def _slerp_reference(q0, q1, u, interpolation):
    """One bone's rotation between two keys, per the textbook formulas in plain floats."""
    if interpolation == "step":
        return list(q0)
    dot = sum(a * b for a, b in zip(q0, q1, strict=True))
    if dot < 0:
        q1, dot = [-b for b in q1], -dot
    if interpolation == "lerp":
        q = [(1 - u) * a + u * b for a, b in zip(q0, q1, strict=True)]
        norm = math.sqrt(sum(c * c for c in q))
        return [c / norm for c in q]
    theta = math.acos(min(dot, 1.0))
    if theta == 0.0:
        return list(q0)
    w0, w1 = math.sin((1 - u) * theta) / math.sin(theta), math.sin(u * theta) / math.sin(theta)
    return [w0 * a + w1 * b for a, b in zip(q0, q1, strict=True)]


def _per_bone_reference(clip, skeleton, times):
    """Poses at times one bone and one time at a time: the segment found by a linear
    walk, held before the first key and after the last."""
    pose = skeleton.rest_pose(len(times))
    for name, track in clip.tracks.items():
        j = skeleton.index(name)
        mode = track.interpolation or clip.interpolation
        keys = list(track.times)
        for n, t in enumerate(times):
            i = 0
            while i + 1 < len(keys) and keys[i + 1] <= t:
                i += 1
            k = min(i + 1, len(keys) - 1)
            u = (
                0.0
                if k == i or mode == "step"
                else min(max((t - keys[i]) / (keys[k] - keys[i]), 0), 1)
            )
            if track.rotations is not None:
                q0, q1 = track.rotations[i].tolist(), track.rotations[k].tolist()
                pose.rotations[n, j] = _slerp_reference(q0, q1, u, mode)
            for channel in ("translations", "scales"):
                values = getattr(track, channel)
                if values is not None:
                    getattr(pose, channel)[n, j] = values[i] + u * (values[k] - values[i])
    return pose


def _edge_case_clip():
    rng = np.random.default_rng(11)
    z = quat_from_axis_angle([0, 0, 1.0], np.radians([10.0, 10.0, 189.0, 100.0]))
    q = quat_from_axis_angle(rng.normal(size=(5, 3)), rng.uniform(-3, 3, 5))
    return Clip(
        "edges",
        {
            # antipodal keys (the same rotation: held), identical keys, 179° apart, 90°
            "j0": Track([0.0, 0.5, 1.0, 1.5, 2.5], rotations=[z[0], -z[0], z[1], z[2], z[3]]),
            # rotation, translation and scale keyed together: one timeline of three channels
            "j1": Track(
                [0.25, 1.0, 2.0],
                rotations=q[:3],
                translations=rng.normal(size=(3, 3)),
                scales=rng.uniform(0.5, 2, (3, 3)),
            ),
            "j2": Track([0.0, 0.7, 1.9, 3.0], rotations=q[1:], interpolation="lerp"),
            "j3": Track([0.5, 1.5], rotations=q[:2], interpolation="step"),
            "j4": Track([1.2], rotations=q[4:]),  # one key: held throughout
            # j5 has no track: rest
        },
    )


@pytest.mark.parametrize("gap_table", [True, False])
def test_sampler_matches_a_per_bone_reference_at_and_between_keys(monkeypatch, gap_table):
    """Both ways of locating segments (rows per gap ahead, or the lookup table at
    sampling time for clips too big for that) give the per-bone formulas to 1e-12:
    antipodal and identical keys, times at every key, before the first and after
    the last."""
    from twin.animation import sampler as clip_module
    from twin.bench.anim import chain_skeleton

    if not gap_table:
        monkeypatch.setattr(clip_module, "_GAP_TABLE_LIMIT", 0)
    sk = chain_skeleton(6)
    clip = _edge_case_clip()
    sampler = ClipSampler(clip, sk)
    assert all((line["gaps"] is not None) == gap_table for line in sampler._lines)
    rng = np.random.default_rng(5)
    times = np.concatenate([[-1.0, 99.0], clip.keyframe_times(), rng.uniform(-0.5, 3.5, 300)])
    got = sampler.sample_many(times)
    ref = _per_bone_reference(clip, sk, times)
    np.testing.assert_allclose(got.rotations, ref.rotations, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.translations, ref.translations, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.scales, ref.scales, rtol=0, atol=1e-12)
    # z0, -z0, z1 = z0: one rotation throughout (q and -q are the same rotation)
    held = got.rotations[(times >= 0) & (times <= 1.0), 0]
    np.testing.assert_allclose(np.abs(held @ clip.tracks["j0"].rotations[0]), 1.0, atol=1e-12)
    # one sample at a time (sample_into) is the same
    one = sk.rest_pose()
    for n in (0, 1, 5, 200):
        sampler.sample_into(times[n], one)
        np.testing.assert_allclose(one.rotations, got.rotations[n], rtol=0, atol=1e-15)
