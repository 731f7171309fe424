"""HardwareSystem end to end: real dynamixel-sdk over a pty to the simulated servos."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.hardware.kit import IDS, CycleLog, omx_skeleton, wait_until, with_joints
from twin.animation.clipfile import load_clip
from twin.animation.player import AnimationPlayer
from twin.animation.sampler import sampler_for
from twin.ecs import World
from twin.hardware.config import load_config
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.safety import GoalLimiter
from twin.hardware.ecs_adapter import HardwareSystem
from twin.hardware.sim import SimBusServer, make_bus
from twin.scene import AnimationSystem, Rig


def _system(sim, config=None, rate=200.0, **kw):
    config = config or load_config()
    return HardwareSystem(
        config,
        omx_skeleton(),
        port=sim.device,
        rate_hz=rate,
        latency_ms=16,
        reply_clock=sim.reply_clock,
        **kw,
    )


def test_drive_puts_the_clips_angles_on_the_servos(sim):
    """Goals match the default clip's joint angles at the times they were sampled for.

    Acceleration is unlimited here, and the wave is slower than the velocity limit, so
    after the first ramp the only difference is rounding to whole ticks."""
    config = with_joints(load_config(), max_acceleration=0.0)
    clip = load_clip()
    hw = _system(sim, config)
    log = CycleLog()
    hw.on_cycle = log
    start = np.array([sim.bus.get(s, "Present Position") for s in IDS])
    with hw:
        hw.start()
        for sid in IDS:
            assert sim.bus.get(sid, "Return Delay Time") == 250
        hw.play(clip, playhead=1.0)
        hw.set_mode("drive")
        assert [sim.bus.get(s, "Return Delay Time") for s in IDS] == [0] * 5
        assert all(sim.bus.servo(s).torque_enabled for s in IDS)
        assert wait_until(lambda: len(log.goals) >= 120)
        goals, times, states = log.arrays()
        last_sent = hw.goal_ticks.copy()
        servo_goals = [sim.bus.get(s, "Goal Position") for s in IDS]
    assert set(states) == {"running"} and hw.fault is None
    jm = JointMap(omx_skeleton(), config)
    sampler = sampler_for(clip, omx_skeleton(), None)
    t = np.array([x for x in times])
    expected = jm.target_ticks(sampler.sample_many(t))
    steps = np.abs(np.diff(goals, axis=0))
    bound = hw.limiter.max_step_ticks(1 / 200)
    assert np.all(steps <= bound)
    # every goal is the limiter's answer to the clip's angles at the time it was sampled
    # for, from the present position at torque-on: replayed here cycle by cycle (cycles a
    # loaded machine skipped show as longer steps of clip time, not as other goals)
    ref = GoalLimiter(config.arrays)
    ref.reset(start)
    replay = np.array([ref.step(target, 1 / 200) for target in expected])
    np.testing.assert_array_equal(goals, replay)
    assert len(goals) >= 120
    # (how closely the goals follow depends on how many cycles a loaded machine skipped,
    # each a longer step of clip time for the same per-cycle limit: the replay above is
    # the behaviour; test_safety checks the limiter's own rule)
    # the clip advanced by clock time, never backwards, at least one cycle's worth a cycle
    assert np.all(np.diff(t) >= 1 / 200 - 1e-9)
    # what was sent last is what the servos hold (they moved on, the sim read it back)
    assert len(servo_goals) == 5 and np.all(np.abs(np.array(servo_goals) - last_sent) <= 15)
    # torque off on exit (config on_exit = torque_off)
    assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def test_drive_through_the_ecs_samples_by_clock_not_frame_rate(sim):
    clip = load_clip()
    sk = omx_skeleton()
    world = World()
    arm = world.create_entity("arm")
    world.add(arm, Rig(sk))
    world.add(arm, AnimationPlayer(clip, loop="repeat"))
    world.add_system(AnimationSystem())
    # no skeleton given: the system takes the rig's from the world
    hw = HardwareSystem(
        load_config(), port=sim.device, rate_hz=100.0, latency_ms=16, reply_clock=sim.reply_clock
    )
    world.add_system(hw)
    with hw:
        hw.start()
        world.update(0.0)  # binds the rig, publishes the player
        hw.set_mode("drive")
        log = CycleLog()
        hw.on_cycle = log
        frames = 0
        last = time.perf_counter()
        while frames < 6 or len(log.goals) < 4 * frames:  # a slow "renderer"
            time.sleep(0.1)
            now = time.perf_counter()
            world.update(now - last)  # the player's time is the clock's, as in a viewer
            last = now
            frames += 1
        err = hw.tracking_error_deg.copy()
        measured = hw.measured_pose
        _, times, _ = log.arrays()
    assert hw.skeleton is sk
    # the bus samples the clip by clock time, between frames too: each cycle its own time
    times = [t for t in times if t is not None]  # (None: a cycle before the first frame)
    assert len(set(times)) > 3 * frames
    assert np.all(np.isfinite(err)) and np.abs(err).max() < 10.0
    assert measured is not None and measured.rotations.shape == (7, 4)


def test_first_move_ramps_from_the_present_position(sim):
    sim.bus.set_position(11, 2600)  # someone left the base turned by 48°
    hw = _system(sim, rate=200.0)
    log = CycleLog()
    hw.on_cycle = log
    with hw:
        hw.start()
        hw.play(load_clip(), playhead=0.0, speed=0.0)  # the clip holds rest (base at 2048)
        hw.set_mode("drive")
        assert wait_until(lambda: len(log.goals) >= 30)
        goals, _, _ = log.arrays()
    base = goals[:, 0]
    step = hw.limiter.max_step_ticks(1 / 200)[0]
    assert 2600 - base[0] <= step  # the first goal is next to where the servo was
    assert np.all(np.diff(base) <= 0) and np.all(np.abs(np.diff(base)) <= step)
    assert base[-1] < 2600 - 100  # and it is on its way


def test_watchdog_holds_when_no_fresh_pose(sim):
    sk = omx_skeleton()
    world = World()
    arm = world.create_entity("arm")
    world.add(arm, Rig(sk))
    world.add(arm, AnimationPlayer(load_clip(), playhead=1.0))
    config = load_config().replace(watchdog_s=0.1)
    hw = HardwareSystem(
        config, port=sim.device, rate_hz=200.0, latency_ms=16, reply_clock=sim.reply_clock
    )
    world.add_system(AnimationSystem())
    world.add_system(hw)
    with hw:
        hw.start()
        world.update(0.0)
        hw.set_mode("drive")
        for _ in range(10):
            time.sleep(0.02)
            world.update(0.02)
        assert hw.state == "running"
        # the render loop stalls: no update() for longer than the watchdog
        assert wait_until(lambda: hw.state == "hold")
        assert wait_until(lambda: not np.any(hw.limiter.velocity))  # braked to a stop
        a = hw.goal_ticks.copy()
        n = hw.cycles
        assert wait_until(lambda: hw.cycles > n + 5)
        b = hw.goal_ticks.copy()
        assert np.array_equal(a, b) and hw.state == "hold"
        world.update(0.02)
        assert wait_until(lambda: hw.state == "running", timeout=30.0)


def test_emergency_stop_turns_torque_off_and_nothing_streams_after_it():
    """Against a simulated chain in its own process with wire-true timing. How fast the stop
    is, is a figure of `twin bench` (hw.estop_ms), not a test."""
    from twin.hardware.sim import SimBusProcess

    with SimBusProcess(IDS, true_timing=True) as sim:
        hw = HardwareSystem(load_config(), omx_skeleton(), port=sim.device, rate_hz=100.0)
        with hw:
            hw.start()
            hw.play(load_clip())
            hw.set_mode("drive")
            time.sleep(0.2)
            assert [sim.bus.get(s, "Torque Enable") for s in IDS] == [1] * 5
            unconfirmed = hw.emergency_stop()
            assert unconfirmed == []
            assert [sim.bus.get(s, "Torque Enable") for s in IDS] == [0] * 5
            assert hw.state == "estop" and hw.mode == "off"
            assert "emergency stop: torque off on every servo" in hw.fault
            n = sim.call("stats")["packets"]
            time.sleep(0.05)
            assert sim.call("stats")["packets"] == n  # nothing streams after the stop
            hw.recover()
            assert hw.state == "idle"


def test_on_exit_hold_keeps_torque(sim):
    hw = _system(sim, load_config().replace(on_exit="hold"))
    with hw:
        hw.start("off")
        hw.play(load_clip())
        hw.set_mode("drive")
        time.sleep(0.05)
    assert all(sim.bus.servo(s).torque_enabled for s in IDS)


def test_mirror_poses_the_rig_from_the_servos(sim):
    sk = omx_skeleton()
    world = World()
    arm = world.create_entity("arm")
    world.add(arm, Rig(sk))
    hw = HardwareSystem(
        load_config(), port=sim.device, rate_hz=200.0, latency_ms=16, reply_clock=sim.reply_clock
    )
    world.add_system(hw)
    ticks = {11: 2048 + 512, 12: 2048 - 256, 13: 2048 + 341, 14: 2048, 15: 2048 + 170}
    for sid, t in ticks.items():
        sim.bus.set_position(sid, t)
    with hw:
        hw.start()
        world.update(0.0)
        hw.set_mode("mirror")
        assert not any(sim.bus.servo(s).torque_enabled for s in IDS)  # movable by hand
        assert wait_until(lambda: hw.cycles > 3)
        world.update(0.01)
        values = sk.joint_values(world.get(arm, Rig).pose)
        np.testing.assert_allclose(np.degrees(values[1:5]), [45.0, -22.5, 341 * 360 / 4096, 0.0])
        slide = 170 * 360 / 4096 / 3819.718634
        np.testing.assert_allclose(values[5:7], [slide, -slide])  # the mimic finger follows
        # a hand turns the base: the rig follows
        sim.bus.move_by_hand(11, -1024)
        assert wait_until(lambda: hw.present_ticks[0] == 2048 - 512)
        world.update(0.01)
        pose = world.get(arm, Rig).pose
        np.testing.assert_allclose(np.degrees(sk.joint_values(pose)[1]), -45.0)
        assert hw.state == "running" and hw.mode == "mirror"


def test_bundled_model_goals_match_the_clip_file_numbers(sim):
    """Independent of the mapping code: expected ticks straight from wave.json's degrees
    (a single-axis slerp is linear in the angle) and the config's formula."""
    import json

    from twin.animation.clipfile import default_clip_path
    from twin.assets import load_model

    doc = json.loads(default_clip_path().read_text())["tracks"]
    config = with_joints(load_config(), max_acceleration=0.0)
    hw = HardwareSystem(
        config,
        load_model().skeleton,
        port=sim.device,
        rate_hz=200.0,
        latency_ms=16,
        reply_clock=sim.reply_clock,
    )
    log = CycleLog()
    hw.on_cycle = log
    with hw:
        hw.start()
        hw.play(load_clip(), playhead=2.0)
        hw.set_mode("drive")
        assert wait_until(lambda: len(log.goals) >= 150)
        goals, times, _ = log.arrays()
    t = np.array(times)
    per_deg = 4096 / 360
    expected = np.stack(
        [2048 + np.interp(t, doc[n]["times"], doc[n]["angle"]) * per_deg
         for n in ("base_yaw", "shoulder", "elbow", "wrist")]
        + [2048 + np.interp(t, doc["gripper"]["times"], doc["gripper"]["position"])
           * 3819.718634 * per_deg],
        axis=1,
    )  # fmt: skip
    # where the goal moved less than the velocity limit allows (the limiter let it follow the
    # clip, not the ramp from rest or a catch-up after a cycle a busy machine dropped),
    # rounding to whole ticks is all that differs
    follow = np.flatnonzero(
        np.all(np.abs(goals[1:] - expected[1:]) < 1.0, axis=1)
        & np.all(np.abs(np.diff(goals, axis=0)) < hw.limiter.max_step_ticks(1 / 200) - 1, axis=1)
    )
    assert len(follow) > 60
    err = np.abs(goals[1:] - expected[1:])[follow]
    assert err.max() <= 0.5 + 1e-6, err.max()


def test_emergency_stop_wins_over_a_switch_to_drive_in_flight(sim):
    """Ctrl-C or the GUI's stop while set_mode('drive') waits for the bus (here: the bus is
    busy with another transaction): the switch must not turn torque back on afterwards,
    even with on_exit = hold, and the state stays estop."""
    import threading

    from twin.errors import HardwareError

    hw = _system(sim, load_config().replace(on_exit="hold"))
    hw.play(load_clip())
    errors = []

    def switch():
        try:
            hw.set_mode("drive")
        except HardwareError as exc:
            errors.append(str(exc))

    with hw:
        hw.start()
        with hw.bus.lock:  # another transaction holds the bus
            t = threading.Thread(target=switch)
            t.start()
            time.sleep(0.2)  # the switch is queued on (or running in) the bus thread
            hw.emergency_stop()
        t.join(5.0)
        time.sleep(0.1)
        assert not any(sim.bus.servo(s).torque_enabled for s in IDS)
        assert hw.state == "estop" and hw.mode == "off"
        assert errors and "emergency stop" in errors[0]
    assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def test_switching_to_drive_while_driving_keeps_the_ramp(sim):
    """The GUI's drive button pressed again mid-move (or any second set_mode('drive')):
    streaming goes on from the goal it had, not from where the lagging servo is, so no
    per-cycle change exceeds the velocity limit and the velocity does not drop to 0."""
    # the stream is allowed faster than the servo can turn (XM430: ~46 rpm), so the servo lags
    config = with_joints(load_config(), max_velocity=np.radians(720.0), max_acceleration=0.0)
    hw = _system(sim, config, rate=200.0)
    log = CycleLog()
    hw.on_cycle = log
    target = hw.skeleton.rest_pose()
    base = hw.skeleton.index("base_yaw")
    from twin.math import quat_from_axis_angle

    target.rotations[base] = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(150.0))
    with hw:
        hw.start()
        sim.bus.set(11, "Velocity Limit", 20)  # 4.6 rpm: the servo lags however fast we run
        hw.set_pose(target)
        hw.set_mode("drive")
        assert wait_until(lambda: len(log.goals) >= 10)
        hw.set_pose(target)
        lag = hw.goal_ticks[0] - hw.present_ticks[0]
        hw.set_mode("drive")  # again
        n = len(log.goals)
        assert wait_until(lambda: len(log.goals) >= n + 5)
        goals, _, states = log.arrays()
    assert lag > 50  # the servo is well behind the goal when the second switch comes
    steps = np.diff(goals[:, 0])
    bound = hw.limiter.max_step_ticks(1 / 200)[0]
    assert np.all(steps >= 0) and np.all(steps <= bound), steps
    assert set(states) == {"running"}


def test_drive_refuses_to_start_from_outside_the_limits(sim):
    """A servo left beyond its joint limit: no goal may lie outside the limits, and the
    nearest limit is a jump at the servo's full speed when torque engages. So drive does
    not start, says which servo, where it is and what to do, and torque stays off. A reading
    less than one cycle's step past the limit starts at the limit."""
    from twin.errors import HardwareError

    config = load_config()
    hi = int(config.arrays.tick_hi[2])  # elbow: +80.2° (base_yaw's ±180° has no outside)
    sim.bus.set_position(13, hi + 100)  # 8.8° past it
    hw = _system(sim, config, rate=200.0)
    log = CycleLog()
    hw.on_cycle = log
    with hw:
        hw.start()
        hw.play(load_clip(), speed=0.0)
        with pytest.raises(HardwareError) as info:
            hw.set_mode("drive")
        message = str(info.value)
        assert "servo 13 (elbow) is at 88.9°, outside its limits -85.9437..80.2141°" in message
        assert "twin mirror" in message
        assert not any(sim.bus.servo(s).torque_enabled for s in IDS)
        assert hw.mode == "off" and hw.state == "idle" and not log.goals
        assert sim.bus.get(13, "Goal Position") != hi  # nothing was sent to it
        step = int(hw.limiter.max_step_ticks(1 / 200)[2])
        sim.bus.set_position(13, hi + step)
        hw.set_mode("drive")
        assert wait_until(lambda: len(log.goals) >= 3)
        goals, _, _ = log.arrays()
    assert goals[0, 2] <= hi and np.all(goals[:, 2] <= hi)


def test_on_exit_hold_brakes_within_the_acceleration_limit(sim):
    """Stopping mid-move with on_exit = hold: the goal must not freeze where it was (a stop
    from full speed in one cycle); it brakes at the acceleration limit, as the watchdog
    does, and the servo holds where that ends."""
    from twin.math import quat_from_axis_angle

    config = load_config().replace(on_exit="hold")  # 180 °/s, 900 °/s² on every joint
    hw = _system(sim, config, rate=200.0)
    target = hw.skeleton.rest_pose()
    base = hw.skeleton.index("base_yaw")
    target.rotations[base] = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(150.0))
    hw.start()
    try:
        hw.set_pose(target)
        hw.set_mode("drive")
        speed = hw.limiter.max_velocity[0] - 200.0  # ticks/s, less the tick kept for rounding

        def full_speed():
            hw.set_pose(target)  # fresh within the watchdog however slow the machine is
            return hw.limiter.velocity[0] >= 0.99 * speed

        assert wait_until(full_speed, poll=0.02)
        hw.set_pose(target)
        last = int(hw.goal_ticks[0])
    finally:
        hw.stop()
    held = sim.bus.get(11, "Goal Position")
    # braking from 1848 ticks/s at 10240 ticks/s² takes v²/2a ≈ 167 ticks
    a = hw.limiter.max_acceleration[0]
    assert held - last == pytest.approx(speed**2 / (2 * a), abs=25), (held, last)
    assert held <= config.arrays.tick_hi[0]
    assert all(sim.bus.servo(s).torque_enabled for s in IDS)


def test_emergency_stop_gets_through_while_drive_configures_the_servos(sim):
    """Entering drive reads and writes each servo's settings (about 20 transactions; each
    takes ~16 ms behind a real USB adapter). The arm may already have torque on (a recovery,
    or holding since an earlier exit): a stop must not wait for all of that."""
    import threading

    from twin.errors import HardwareError

    for sid in IDS:
        sim.bus.set(sid, "Torque Enable", 1)
    # a long reply timeout (2 × 50 + 2 ms), so that five slow replies fit one sync read
    hw = HardwareSystem(
        load_config(), omx_skeleton(), port=sim.device, latency_ms=50, reply_clock=sim.reply_clock
    )
    hw.play(load_clip())
    errors = []

    def switch():
        try:
            hw.set_mode("drive")
        except HardwareError as exc:
            errors.append(str(exc))

    with hw:
        hw.start()
        sim.bus.delay_replies(0.015)
        n = sim.bus.counts["packets"]
        t = threading.Thread(target=switch)
        t.start()
        assert wait_until(lambda: sim.bus.counts["packets"] >= n + 2)  # configuring
        assert hw.emergency_stop() == []
        configured = [sim.bus.get(s, "Return Delay Time") == 0 for s in IDS]
        t.join(10.0)
        assert not any(sim.bus.servo(s).torque_enabled for s in IDS)
        assert hw.state == "estop" and errors and "emergency stop" in errors[0]
    # the stop came in between two servos' settings: it did not wait for the whole switch
    assert not all(configured), configured


def test_a_failed_torque_on_leaves_no_servo_holding():
    """Torque-on goes servo by servo; when one refuses (here servo 13 answers 'result fail'),
    drive does not start, and the servos already switched on must not stay on: the exit
    would not turn them off (on_exit = torque_off), since drive never began."""
    from twin.errors import HardwareError
    from twin.hardware.dxl import packet as p
    from twin.hardware.sim import SimServo

    class RefusesTorque(SimServo):
        def check_write(self, address, data):
            if address <= 64 < address + len(data) and data[64 - address] == 1:
                return p.ERR_RESULT_FAIL
            return super().check_write(address, data)

    bus = make_bus([11, 12, 14, 15])
    bus.add(RefusesTorque(13, clock=bus.clock))
    with SimBusServer(bus) as sim:
        hw = _system(sim)
        with hw:
            hw.start()
            hw.play(load_clip())
            with pytest.raises(HardwareError, match=r"servo 13 \(elbow\).*result fail"):
                hw.set_mode("drive")
            assert hw.mode == "off" and hw.state == "idle"
            assert not any(sim.bus.servo(s).torque_enabled for s in IDS)
        assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def test_play_refuses_a_clip_for_other_joints_at_once(sim):
    """A clip the model cannot play would make every cycle hold, silently, with the state
    still 'running': play() says so instead."""
    from twin.animation.clip import Clip, Track
    from twin.errors import TwinError

    track = Track(np.array([0.0, 1.0]), values=np.array([0.0, 1.0]), value_kind="angle")
    clip = Clip("nose", {"nose": track})
    hw = _system(sim)
    with pytest.raises(TwinError, match="nose"):
        hw.play(clip)
