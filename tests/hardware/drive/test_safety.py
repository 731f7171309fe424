"""Goal limiting: limits, velocity and acceleration per cycle, ramps, NaN, fault counting.

The property tests run the real mapping and limiter on arbitrary configs and clips:
no goal ever leaves the joint limits and no per-cycle change exceeds the velocity
limit (floor(max velocity × dt) ticks; one tick where that is below one tick)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.hardware.kit import omx_skeleton, with_joints
from twin.animation.clip import Clip, Track
from twin.animation.sampler import sampler_for
from twin.hardware.config import JointConfig, load_config
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.safety import FaultMonitor, GoalLimiter


def _run(limiter, targets, dt):
    return np.array([limiter.step(t, dt) for t in targets])


def _assert_safe(limiter, goals, previous, dt):
    lo, hi = limiter.lo, limiter.hi
    assert np.all(goals >= lo) and np.all(goals <= hi), "goal outside the joint limits"
    steps = np.abs(np.diff(np.vstack([previous, goals]), axis=0))
    bound = limiter.max_step_ticks(dt)
    assert np.all(steps <= bound), f"per-cycle change {steps.max()} > bound {bound}"


def test_clamps_targets_and_holds_on_nan():
    config = load_config()
    lim = GoalLimiter(config.arrays)
    lim.reset(np.full(5, 2048))
    targets = [np.array([1e9, -1e9, np.nan, np.inf, 2048.0])] * 400
    goals = _run(lim, targets, 0.01)
    assert goals[-1, 0] == config.arrays.tick_hi[0]
    assert goals[-1, 1] == config.arrays.tick_lo[1]
    assert np.all(goals[:, 2] == 2048) and np.all(goals[:, 3] == 2048)
    _assert_safe(lim, goals, np.full(5, 2048), 0.01)


def test_first_move_ramps_from_the_present_position():
    config = load_config()
    lim = GoalLimiter(config.arrays)
    first = lim.reset(np.array([2600, 2048, 2048, 2048, 2048]))
    assert first[0] == 2600  # starts where the servo is, not where the clip is
    goals = _run(lim, [np.full(5, 2048.0)] * 200, 0.01)
    steps = np.diff(np.concatenate([[2600], goals[:, 0]]))
    assert np.all(steps <= 0)  # monotonic toward the target, no overshoot
    # acceleration: 900 °/s² = 10.24 ticks/s² per ... the first steps grow gradually
    a = 900 * 4096 / 360 * 0.01**2  # ticks per cycle²
    assert abs(steps[0]) <= a + 1 and abs(steps[1]) <= 2 * a + 1
    assert abs(steps).max() <= lim.max_step_ticks(0.01)[0]
    assert goals[-1, 0] == 2048  # and it gets there


def test_present_outside_the_limits_starts_at_the_nearest_limit():
    config = load_config()
    lim = GoalLimiter(config.arrays)
    first = lim.reset(np.array([2048, 100, 4000, 2048, 2048]))
    assert first[2] == config.arrays.tick_hi[2] and first[1] == config.arrays.tick_lo[1]


def test_hold_brakes_to_a_stop():
    config = load_config()
    lim = GoalLimiter(config.arrays)
    lim.reset(np.full(5, 2048))
    _run(lim, [np.full(5, 3000.0)] * 30, 0.01)  # moving fast
    held = np.array([lim.hold(0.01) for _ in range(100)])
    assert np.all(np.diff(held[-20:], axis=0) == 0)  # stopped
    assert np.all(held[-1] < 3000)  # did not carry on to the old target
    _assert_safe(lim, held, held[0], 0.01)


@st.composite
def joint_configs(draw, n):
    joints = []
    for i in range(n):
        direction = draw(st.sampled_from([1, -1]))
        zero = draw(st.integers(600, 3500))
        span_lo = draw(st.floats(1.0, min(zero, 4095 - zero) * 360 / 4096 - 0.1))
        lo = -draw(st.floats(0.5, span_lo))
        hi = draw(st.floats(0.5, span_lo))
        joints.append(
            JointConfig(
                name=f"j{i}",
                servo_id=i + 1,
                model="XM430-W350",
                zero_offset_ticks=zero,
                direction=direction,
                min_rad=math.radians(lo),
                max_rad=math.radians(hi),
                max_velocity=math.radians(draw(st.floats(1.0, 1000.0))),
                max_acceleration=math.radians(draw(st.sampled_from([0.0, 50.0, 900.0, 1e5]))),
            )
        )
    return joints


@settings(max_examples=150, deadline=None)
@given(
    joint_configs(3),
    st.lists(
        st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=3, max_size=3),
        min_size=1,
        max_size=60,
    ),  # fmt: skip
    st.sampled_from([1e-3, 0.005, 0.01, 0.05]),
    st.lists(st.integers(-500, 4600), min_size=3, max_size=3),
)
def test_property_limiter_never_leaves_limits_or_exceeds_velocity(joints, targets, dt, present):
    config = load_config().replace(joints=joints)
    lim = GoalLimiter(config.arrays)
    first = lim.reset(np.array(present))
    goals = _run(lim, [np.array(t, dtype=float) for t in targets], dt)
    inside = (np.array(present) >= lim.lo) & (np.array(present) <= lim.hi)
    # a present position inside the limits is where the first goal is
    assert np.all(first[inside] == np.array(present)[inside])
    _assert_safe(lim, goals, first, dt)


class ArrayLimiter:
    """The limiter's rule written as whole-array numpy expressions (how GoalLimiter once
    computed it): the joint-by-joint loop must give the same floats, not just the same
    goals, or a long drive could drift apart from it."""

    def __init__(self, lim: GoalLimiter):
        self.lo, self.hi = lim.lo, lim.hi
        self.max_velocity, self.max_acceleration = lim.max_velocity, lim.max_acceleration

    def reset(self, present):
        self.position = np.clip(np.asarray(present, dtype=float), self.lo, self.hi)
        self.velocity = np.zeros_like(self.lo)
        return np.rint(self.position).astype(np.int64)

    def step(self, target, dt):
        dt = max(float(dt), 1e-6)
        x = self.position
        target = np.asarray(target, dtype=float)
        target = np.clip(np.where(np.isfinite(target), target, x), self.lo, self.hi)
        s = self.max_velocity * dt
        s = np.where(s >= 1.0, s - 1.0, s)
        a = self.max_acceleration * dt * dt
        d = target - x
        dist = np.abs(d)
        with np.errstate(invalid="ignore", over="ignore"):
            brake = np.where(
                np.isfinite(a), a * (np.sqrt(0.25 + 2.0 * dist / np.where(a > 0, a, 1)) - 0.5), dist
            )
        want = np.sign(d) * np.minimum(np.minimum(dist, s), brake)
        v_prev = self.velocity * dt
        step = np.clip(np.clip(want, v_prev - a, v_prev + a), -s, s)
        new = np.clip(x + step, self.lo, self.hi)
        self.velocity = (new - x) / dt
        self.position = new
        return np.rint(new).astype(np.int64)


@settings(max_examples=40, deadline=None)
@given(
    joint_configs(3),
    st.lists(
        st.tuples(
            st.lists(st.floats(-1000, 5000) | st.sampled_from([np.nan, np.inf, -np.inf]),
                     min_size=3, max_size=3),
            st.sampled_from([1e-7, 1e-4, 1e-3, 0.01, 0.0137, 0.05]),
            st.integers(1, 120),
        ),
        min_size=1,
        max_size=10,
    ),
    st.lists(st.integers(-500, 4600), min_size=3, max_size=3),
)  # fmt: skip
def test_limiter_gives_the_array_rules_floats_step_by_step(joints, steps, present):
    lim = GoalLimiter(load_config().replace(joints=joints).arrays)
    ref = ArrayLimiter(lim)
    assert np.array_equal(lim.reset(present), ref.reset(present))
    for target, dt, cycles in steps:
        for _ in range(cycles):  # long enough to arrive: braking on the last ticks
            assert np.array_equal(lim.step(np.array(target), dt), ref.step(target, dt))
            assert np.array_equal(lim.position, ref.position)
            assert np.array_equal(lim.velocity, ref.velocity)
        if cycles % 3 == 0:
            assert np.array_equal(lim.hold(dt), ref.step(ref.position, dt))


@st.composite
def clips(draw, names):
    tracks = {}
    for name in names:
        k = draw(st.integers(1, 5))
        times = np.cumsum(draw(st.lists(st.floats(0.01, 2.0), min_size=k, max_size=k)))
        if name == "gripper":
            values = draw(st.lists(st.floats(-0.2, 0.2), min_size=k, max_size=k))
            tracks[name] = Track(times, values=np.array(values), value_kind="position")
        else:
            values = draw(st.lists(st.floats(-4.0, 4.0), min_size=k, max_size=k))
            tracks[name] = Track(times, values=np.array(values), value_kind="angle")
    interp = draw(st.sampled_from(["slerp", "lerp", "step"]))
    return Clip("random", tracks, interp)


@settings(max_examples=60, deadline=None)
@given(
    clips(["base_yaw", "shoulder", "elbow", "wrist", "gripper"]),
    joint_configs(5),
    st.sampled_from([0.002, 0.01, 0.04]),
    st.floats(0.05, 3.0),
)
def test_property_arbitrary_clips_and_configs_stay_safe(clip, joints, dt, speed):
    """The drive pipeline (sample by time → twist/slide → ticks → limiter) on any clip."""
    names = ["base_yaw", "shoulder", "elbow", "wrist", "gripper"]
    joints = [dataclasses.replace(j, name=n) for j, n in zip(joints, names, strict=True)]
    joints[4] = dataclasses.replace(joints[4], ratio=math.radians(3000.0))
    config = load_config().replace(joints=joints)
    sk = omx_skeleton()
    jm = JointMap(sk, config)
    sampler = sampler_for(clip, sk, None)
    lim = GoalLimiter(config.arrays)
    first = lim.reset(config.arrays.zero.astype(int))
    times = np.arange(0, clip.duration + 0.5, dt) * speed
    poses = sampler.sample_many(times)
    targets = jm.target_ticks(poses)
    goals = _run(lim, targets, dt)
    _assert_safe(lim, goals, first, dt)


def test_default_arm_follows_the_default_clip_within_its_limits():
    """With the default config the wave is slower than every limit: goals follow it."""
    from twin.animation.clipfile import load_clip

    config = with_joints(load_config(), max_acceleration=0.0)
    sk = omx_skeleton()
    jm = JointMap(sk, config)
    clip = load_clip()
    dt = 0.01
    times = np.arange(0.0, clip.duration, dt)
    targets = jm.target_ticks(sampler_for(clip, sk, None).sample_many(times))
    lim = GoalLimiter(config.arrays)
    lim.reset(np.rint(targets[0]).astype(int))
    goals = _run(lim, targets, dt)
    assert np.abs(goals - targets).max() <= 0.5 + 1e-9  # rounding only


def test_fault_monitor_names_servo_and_reason_after_n_failures():
    m = FaultMonitor(3)
    assert m.failure({"servo 12 (shoulder)": "no reply (timeout)"}) is None
    m.success()
    assert m.failure({"servo 12 (shoulder)": "no reply (timeout)"}) is None
    assert m.failure({"servo 12 (shoulder)": "no reply (timeout)"}) is None
    msg = m.failure({"servo 12 (shoulder)": "no reply (timeout)"})
    assert msg == (
        "communication fault after 3 consecutive failed cycles: "
        "servo 12 (shoulder): no reply (timeout)"
    )
