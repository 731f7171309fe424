"""Clip targets: joint-value clips interpolated straight to ticks give the pose path's
numbers; clips where they would not go through the pose; a long random drive sends the
same goals either way."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tests.hardware.kit import MemoryBus, omx_skeleton
from twin.animation.clip import Clip, ClipError, Track
from twin.animation.clipfile import load_clip
from twin.hardware.config import load_config
from twin.hardware.drive.controller import DriveController, Source
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.states import DriveState
from twin.hardware.drive.targets import JointValueTargets, PoseTargets, clip_targets

CONFIG = load_config()
SKELETON = omx_skeleton()  # the elbow's rest is tilted: values are relative to rest
DRIVE_SKELETON = replace(SKELETON, mimic={})  # what drive samples with
JOINT_MAP = JointMap(SKELETON, CONFIG)
TICKS_PER_DEG = 4096 / 360
GRIPPER_TICKS_PER_M = 3819.718634 * TICKS_PER_DEG  # the config's ratio_deg_per_m


def _angles(times, degrees, interpolation=None) -> Track:
    return Track(times, values=np.radians(degrees), value_kind="angle",
                 interpolation=interpolation)  # fmt: skip


def _slide(times, metres, interpolation=None) -> Track:
    return Track(times, values=metres, value_kind="position", interpolation=interpolation)


def _both(clip):
    """(direct, pose path) targets of clip."""
    direct = clip_targets(clip, DRIVE_SKELETON, JOINT_MAP)
    pose = clip_targets(clip, DRIVE_SKELETON, JOINT_MAP, joint_values=False)
    assert isinstance(direct, JointValueTargets) and isinstance(pose, PoseTargets)
    return direct, pose


def _same(direct, pose, times):
    for at in times:
        np.testing.assert_allclose(direct.ticks(at), pose.ticks(at), rtol=0, atol=1e-9)


def test_between_keys_the_value_moves_linearly_in_ticks():
    clip = Clip("c", {"shoulder": _angles([0, 2], [10, 50]), "elbow": _angles([0, 2], [0, -30])})
    direct, pose = _both(clip)
    ticks = direct.ticks(0.5)  # a quarter of the way
    assert ticks[1] == pytest.approx(2048 + 20 * TICKS_PER_DEG, abs=1e-9)
    assert ticks[2] == pytest.approx(2048 - 7.5 * TICKS_PER_DEG, abs=1e-9)
    assert ticks[0] == ticks[3] == 2048  # joints without a track stay at rest
    _same(direct, pose, np.linspace(0, 2, 41))


def test_before_the_first_key_after_the_last_and_exactly_on_keys():
    clip = Clip("c", {
        "shoulder": _angles([1.0, 2.0, 3.0], [20, -10, 30]),  # starts after the clip's 0
        "wrist": _angles([0.0, 1.5], [5, 45]),  # ends before the clip's end
    })  # fmt: skip
    direct, pose = _both(clip)
    assert direct.ticks(0.25)[1] == pytest.approx(2048 + 20 * TICKS_PER_DEG)  # first key
    assert direct.ticks(2.5)[3] == pytest.approx(2048 + 45 * TICKS_PER_DEG)  # last key
    for at, deg in ((1.0, 20), (2.0, -10), (3.0, 30)):
        assert direct.ticks(at)[1] == pytest.approx(2048 + deg * TICKS_PER_DEG, abs=1e-9)
    keys = [0.0, 1.0, 1.5, 2.0, 3.0]
    _same(direct, pose, keys + [-1.0, 0.25, 1.25, 1.75, 2.999999, 3.0, 10.0])


def test_a_single_key_holds_everywhere():
    clip = Clip("c", {"base_yaw": _angles([0.7], [-120]), "gripper": _slide([0.0], [0.004])})
    direct, pose = _both(clip)
    for at in (0.0, 0.7, 5.0):
        assert direct.ticks(at)[0] == pytest.approx(2048 - 120 * TICKS_PER_DEG)
        assert direct.ticks(at)[4] == pytest.approx(2048 + 0.004 * GRIPPER_TICKS_PER_M)
    _same(direct, pose, [0.0, 0.7, 5.0])


def test_step_keys_hold_until_the_next_key():
    clip = Clip("c", {"elbow": _angles([0, 1, 2], [0, 40, -40])}, interpolation="step")
    direct, pose = _both(clip)
    assert direct.ticks(0.999)[2] == 2048
    assert direct.ticks(1.0)[2] == pytest.approx(2048 + 40 * TICKS_PER_DEG)
    _same(direct, pose, [0.0, 0.5, 0.999, 1.0, 1.5, 2.0, 3.0])


def test_the_gripper_slides_linearly_and_its_mimic_moves_no_servo():
    # the mirror finger mimics the gripper; a track of its own must not move the gripper
    clip = Clip("c", {
        "gripper": _slide([0, 1], [0.0, 0.01], interpolation="lerp"),
        "gripper_mirror": _slide([0, 1], [0.02, -0.01]),
    })  # fmt: skip
    direct, pose = _both(clip)
    assert direct.ticks(0.5)[4] == pytest.approx(2048 + 0.005 * GRIPPER_TICKS_PER_M)
    _same(direct, pose, np.linspace(0, 1, 11))
    only_mimic = Clip("m", {"gripper_mirror": _slide([0, 1], [0.0, 0.01])})
    direct, pose = _both(only_mimic)
    assert direct.ticks(0.5) == [2048.0] * 5
    _same(direct, pose, [0.5])


def test_loop_wrap_follows_the_players_clock():
    clip = Clip("c", {"shoulder": _angles([0, 1, 2], [0, 60, 0])})
    direct, pose = _both(clip)
    for loop in ("repeat", "pingpong", "once"):
        src = Source(wall=10.0, clip=clip, playhead=1.9, speed=1.0, playing=True, loop=loop)
        for t in (10.05, 10.0999, 10.1, 10.1001, 10.15, 12.0, 13.9):
            at = src.time_at(t)
            _same(direct, pose, [at])
    wrapped = Source(10.0, clip, 1.9, 1.0, True, "repeat").time_at(10.15)
    assert direct.ticks(wrapped)[1] == pytest.approx(2048 + 3 * TICKS_PER_DEG)  # at 0.05 s


def test_the_bundled_clip_goes_straight_to_ticks():
    direct, pose = _both(load_clip())
    _same(direct, pose, np.linspace(-0.5, 8.5, 901))


@pytest.mark.parametrize(
    "tracks, why",
    [
        ({"elbow": _angles([0, 1], [-100, 100])}, "keys 200° apart: slerp takes the short way"),
        ({"base_yaw": _angles([0, 1], [0, 180])}, "a half turn: the arc is ambiguous"),
        ({"base_yaw": _angles([0], [190])}, "beyond ±180°: the joint map reads it wrapped"),
        ({"wrist": _angles([0, 1], [0, 30], "lerp")}, "normalised lerp of rotations"),
        ({"wrist": Track([0], rotations=[[0, 0, 0.1, 1]])}, "rotation keys"),
    ],
)
def test_clips_the_direct_path_would_not_match_go_through_the_pose(tracks, why):
    clip = Clip("c", dict(tracks))
    assert isinstance(clip_targets(clip, DRIVE_SKELETON, JOINT_MAP), PoseTargets), why


def test_keys_more_than_half_a_turn_apart_really_differ():
    # why the direct path stops short of 180°: the pose path turns the other way round
    clip = Clip("c", {"elbow": _angles([0, 1], [-100, 110])})
    pose = clip_targets(clip, DRIVE_SKELETON, JOINT_MAP)
    assert pose.ticks(0.5)[2] == pytest.approx(2048 - 175 * TICKS_PER_DEG)  # not +5°


def test_a_lerp_track_holding_one_value_and_untracked_scales_stay_direct():
    clip = Clip("c", {
        "wrist": _angles([0, 1], [30, 30], "lerp"),
        "shoulder": Track([0, 1], scales=[[1, 1, 1], [2, 2, 2]]),
    })  # fmt: skip
    direct, pose = _both(clip)
    _same(direct, pose, [0.0, 0.5, 1.0])


def test_chosen_once_per_clip_and_again_after_an_edit():
    clip = Clip("c", {"shoulder": _angles([0, 1], [0, 30])})
    first = clip_targets(clip, DRIVE_SKELETON, JOINT_MAP)
    assert clip_targets(clip, DRIVE_SKELETON, JOINT_MAP, first) is first
    clip.set_key("shoulder", 2.0, value=math.radians(-170))  # 200° from the last key
    edited = clip_targets(clip, DRIVE_SKELETON, JOINT_MAP, first)
    assert isinstance(edited, PoseTargets)
    assert clip_targets(clip, DRIVE_SKELETON, JOINT_MAP, edited) is edited
    assert not isinstance(clip_targets(clip, DRIVE_SKELETON, JOINT_MAP, first, False),
                          JointValueTargets)  # fmt: skip


def test_a_clip_the_rig_cannot_play_is_refused_as_sampling_refuses_it():
    with pytest.raises(ClipError, match="animates joints the model lacks: tail"):
        clip_targets(Clip("c", {"tail": _angles([0], [0])}), DRIVE_SKELETON, JOINT_MAP)
    with pytest.raises(ClipError, match="gives position values but the model's joint is revolute"):
        clip_targets(Clip("c", {"elbow": _slide([0], [0.01])}), DRIVE_SKELETON, JOINT_MAP)


# ------------------------------------------------------------------ a long random drive


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _random_values(rng, j, k, reach=1.0):
    """k values of servo j's joint inside its limits (reach > 1: a little past them)."""
    lo, hi = CONFIG.arrays.min_rad[j], CONFIG.arrays.max_rad[j]
    lo, hi = max(lo, -1.4), min(hi, 1.4)  # base_yaw's ±180°: keys mostly under 180° apart
    return rng.uniform(lo * reach, hi * reach, k) / JOINT_MAP.ratio[j]


def _random_clip(rng) -> Clip:
    """Joint-value tracks of random servos (random keys, step or slerp, the mimic finger,
    a fixed joint's transform); one clip in four with something only the pose path
    plays: rotation keys, keys over 180° apart, lerp of rotations."""
    tracks = {}
    for j, joint in enumerate(CONFIG.joints):
        if rng.random() < 0.15:
            continue
        k = int(rng.integers(1, 7))
        times = np.cumsum(rng.uniform(0.02, 1.5, k)) - rng.uniform(0, 0.5)
        times = np.maximum(times, 0.0)
        times = times[np.concatenate([[True], np.diff(times) > 0])]
        values = _random_values(rng, j, len(times), reach=1.1)
        interp = rng.choice([None, None, None, "step", "slerp"])
        if JOINT_MAP.types[j] == "prismatic" and rng.random() < 0.5:
            interp = "lerp"
        kind = "position" if JOINT_MAP.types[j] == "prismatic" else "angle"
        tracks[joint.name] = Track(times, values=values, value_kind=kind, interpolation=interp)
    if rng.random() < 0.3:
        tracks["gripper_mirror"] = _slide(np.sort(rng.uniform(0, 3, 2)) + [0, 0.1],
                                          rng.uniform(-0.01, 0.02, 2))  # fmt: skip
    if rng.random() < 0.2:
        tracks["base"] = Track([0.0, 1.0], translations=[[0, 0, 0], [0, 0.1, 0]])
    pose_only = rng.choice(["rotations", "half turn", "lerp"]) if rng.random() < 0.25 else ""
    revolute = [n for n in ("base_yaw", "shoulder", "elbow", "wrist") if n in tracks]
    if pose_only and revolute:
        name = str(rng.choice(revolute))
        t = tracks[name]
        if pose_only == "rotations":
            full = np.zeros((len(t.times), SKELETON.joint_count))
            full[:, SKELETON.index(name)] = t.values
            rotations = SKELETON.pose_from_values(full).rotations[:, SKELETON.index(name)]
            tracks[name] = Track(t.times, rotations=rotations, interpolation=t.interpolation)
        elif pose_only == "half turn":
            tracks[name] = _angles([0.0, 1.0, 2.5], [-100, 110, -30])
        else:
            tracks[name] = Track(t.times, values=t.values, value_kind="angle", interpolation="lerp")
    if not tracks:
        tracks["shoulder"] = _angles([0.0], [10])
    return Clip("random", tracks, interpolation=str(rng.choice(["slerp", "slerp", "step"])))


def _random_pose(rng):
    values = np.array([_random_values(rng, j, 1)[0] for j in range(len(CONFIG.joints))])
    return JOINT_MAP.pose_from_values(values)


@pytest.mark.parametrize("rate_hz", [0.0, 100.0])
def test_a_long_random_drive_sends_the_pose_paths_goals(rate_hz):
    """Both paths through the real controller, fed the same clips, speeds, loops, pose
    targets, edits, mode switches, emergency stops and irregular cycles: every goal sent
    is the same integer."""
    rng = np.random.default_rng(11 + int(rate_hz))
    clock = Clock()
    buses = [MemoryBus(CONFIG.servo_ids).open() for _ in range(2)]
    pose_path, direct = ctls = [
        DriveController(CONFIG, bus, rate_hz, SKELETON, clock, joint_value_clips=flag)
        for bus, flag in zip(buses, (False, True), strict=True)
    ]
    clip = _random_clip(rng)
    for c in ctls:
        c.play(clip)
        c.enter_drive(c.estops)
    cycles = direct_cycles = pose_clip_cycles = 0
    while cycles < 4000:
        r = rng.random()
        if r < 0.02:
            clip = _random_clip(rng)
            playhead = float(rng.uniform(-2, 10))
            speed = float(rng.choice([1.0, 1.0, 0.5, 2.0, -1.0, 0.0, rng.uniform(-3, 3)]))
            loop = str(rng.choice(["repeat", "pingpong", "once"]))
            for c in ctls:
                c.play(clip, playhead, speed, loop)
        elif r < 0.03:
            pose = _random_pose(rng)
            for c in ctls:
                c.set_pose(pose)
        elif r < 0.04:
            valued = [n for n, t in clip.tracks.items() if t.values is not None]
            if valued:
                name = str(rng.choice(valued))
                j = CONFIG.joint_names.index(name) if name in CONFIG.joint_names else 4
                clip.set_key(name, float(rng.uniform(0, 6)), value=_random_values(rng, j, 1)[0])
        elif r < 0.045:
            for c in ctls:
                c.enter_off(apply_exit=True)
                c.enter_drive(c.estops)
        elif r < 0.048:
            for c in ctls:
                c.emergency_stop()
                c.recover(c.estops)
                c.enter_drive(c.estops)
        else:
            clock.t += float(rng.choice([rng.uniform(1e-4, 0.02), rng.uniform(0.02, 0.3)],
                                        p=[0.95, 0.05]))  # fmt: skip
            t_next = None if rng.random() < 0.3 else clock.t + float(rng.uniform(1e-4, 0.02))
            for c in ctls:
                c.last_cycle_s = 0.004
                c.cycle(clock.t, t_next)
            assert pose_path.state is direct.state, cycles
            assert np.array_equal(direct.goal_ticks, pose_path.goal_ticks), (
                f"cycle {cycles}: {direct.goal_ticks} != {pose_path.goal_ticks}"
            )
            assert direct.animation_time == pose_path.animation_time
            cycles += 1
            if direct.state is DriveState.RUNNING and direct.source.clip is not None:
                if isinstance(direct._targets, JointValueTargets):
                    direct_cycles += 1
                else:
                    pose_clip_cycles += 1
    sent = [bus.goals() for bus in buses]
    assert sent[0].shape == sent[1].shape and np.array_equal(sent[0], sent[1])
    assert len(np.unique(sent[1], axis=0)) > cycles // 3  # the arm moved, most of the time
    assert direct_cycles > cycles / 2 and pose_clip_cycles > cycles / 20
