"""The drive controller without a port: its state machine alone, then the controller over a
ServoBus in memory (order of bus calls, values, states; no clock but the one passed in)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.hardware.kit import MemoryBus, omx_skeleton
from twin.animation.clipfile import load_clip
from twin.errors import HardwareError
from twin.hardware.config import load_config
from twin.hardware.drive.controller import DriveController
from twin.hardware.drive.states import (
    TRANSITIONS,
    DriveState,
    DriveStateMachine,
    Event,
    Mode,
    parse_mode,
)
from twin.hardware.dxl.bus import DynamixelBus
from twin.hardware.dxl.servo_bus import ServoBus

S, E = DriveState, Event
IDS = [11, 12, 13, 14, 15]


def test_both_buses_implement_the_protocol():
    assert isinstance(MemoryBus(IDS), ServoBus)
    assert isinstance(DynamixelBus("/dev/null", 1_000_000, IDS), ServoBus)


def test_a_drive_session_through_the_table():
    m = DriveStateMachine()
    assert (m.mode, m.state, m.active) == (Mode.OFF, S.IDLE, False)
    assert not m.fire(E.SOURCE_LOST)  # nothing to lose while idle
    m.fire(E.DRIVE_STARTED)
    assert (m.mode, m.state, m.streaming) == (Mode.DRIVE, S.RUNNING, True)
    m.fire(E.SOURCE_LOST)
    assert m.state is S.HOLD and m.streaming and m.active
    m.fire(E.SOURCE_FRESH)
    assert m.state is S.RUNNING
    m.fire(E.COMM_FAULT, "servo 12: no reply")
    assert (m.mode, m.state, m.fault, m.resume_mode) == (
        Mode.DRIVE, S.FAULT, "servo 12: no reply", Mode.DRIVE
    )  # fmt: skip
    assert not m.active
    m.fire(E.STOPPED)  # switching off keeps the fault to be recovered, and what to resume
    assert (m.mode, m.state, m.resume_mode) == (Mode.OFF, S.FAULT, Mode.DRIVE)
    m.fire(E.RECOVERED)
    assert (m.mode, m.state, m.fault) == (Mode.OFF, S.IDLE, None)


@pytest.mark.parametrize("state", list(DriveState))
def test_an_emergency_stop_wins_from_every_state(state):
    m = DriveStateMachine()
    m.state, m.mode = state, Mode.DRIVE
    m.fire(E.EMERGENCY_STOP, "stop")
    assert (m.mode, m.state) == (Mode.OFF, S.ESTOP)
    # a cycle that ends after the stop does not overwrite it
    assert not m.fire(E.COMM_FAULT, "late") and not m.fire(E.HARDWARE_ALERT, "late")
    assert m.state is S.ESTOP and m.fault == "stop"
    assert not m.fire(E.SOURCE_FRESH) and not m.fire(E.SOURCE_LOST)


def test_table_covers_what_the_states_promise():
    for s in DriveState:
        assert TRANSITIONS[(s, E.DRIVE_STARTED)] is S.RUNNING
        assert TRANSITIONS[(s, E.EMERGENCY_STOP)] is S.ESTOP
        assert (s, E.RECOVERED) in TRANSITIONS or s in (S.IDLE, S.RUNNING, S.HOLD)
    assert {k[0] for k in TRANSITIONS if k[1] is E.SOURCE_LOST} == {S.RUNNING}
    assert parse_mode("mirror") is Mode.MIRROR
    with pytest.raises(HardwareError, match="unknown hardware mode 'fly'"):
        parse_mode("fly")


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _controller(positions=None, **config_changes):
    config = load_config().replace(**config_changes)
    bus = MemoryBus(IDS, positions).open()
    clock = Clock()
    ctl = DriveController(config, bus, 100.0, omx_skeleton(), clock)
    return ctl, bus, clock


def _run(ctl, clock, n, period=0.01):
    for _ in range(n):
        clock.t += period
        ctl.cycle(clock.t, clock.t + period)


def test_entering_drive_writes_present_as_goal_before_torque_on():
    ctl, bus, clock = _controller([2048, 2100, 2048, 2048, 2048])
    ctl.play(load_clip(), playhead=0.0, speed=0.0)
    ctl.enter_drive(ctl.estops)
    kinds = [e[0] for e in bus.log]
    assert kinds == ["configure", "request", "goals", "torque"]
    assert list(bus.log[2][1]) == [2048, 2100, 2048, 2048, 2048]
    assert bus.torque.all() and ctl.state is S.RUNNING and ctl.mode is Mode.DRIVE
    _run(ctl, clock, 50)
    goals = bus.goals()[1:]
    # one write and one read per cycle, in that order
    assert [e[0] for e in bus.log[4:10]] == ["goals", "request"] * 3
    step = ctl.limiter.max_step_ticks(0.01)[1]
    assert np.all(np.abs(np.diff(goals[:, 1])) <= step) and goals[-1, 1] < 2100


def test_watchdog_holds_then_resumes_with_a_fresh_pose():
    ctl, bus, clock = _controller(watchdog_s=0.1)
    ctl.set_pose(omx_skeleton().rest_pose())
    ctl.enter_drive(ctl.estops)
    _run(ctl, clock, 5)
    assert ctl.state is S.RUNNING
    _run(ctl, clock, 10)
    assert ctl.state is S.HOLD
    n = len(bus.goals())
    _run(ctl, clock, 5)
    held = bus.goals()[n:]
    assert np.all(held == held[0])  # at rest already: the hold repeats the goal
    ctl.set_pose(omx_skeleton().rest_pose())
    _run(ctl, clock, 1)
    assert ctl.state is S.RUNNING


def test_lost_replies_fault_naming_the_servo_then_recover_resumes_drive():
    ctl, bus, clock = _controller(max_comm_failures=3)
    ctl.play(load_clip())
    ctl.enter_drive(ctl.estops)
    bus.silent = {13}
    _run(ctl, clock, 2)
    assert ctl.state is S.RUNNING
    _run(ctl, clock, 1)
    assert ctl.state is S.FAULT and "servo 13: no reply (timeout)" in ctl.fault
    n = len(bus.log)
    _run(ctl, clock, 3)
    assert len(bus.log) == n  # streaming stopped
    bus.silent = set()
    ctl.recover(ctl.estops)
    assert (ctl.mode, ctl.state, ctl.fault) == (Mode.DRIVE, S.RUNNING, None)


def test_hardware_alert_reboots_on_recover():
    ctl, bus, clock = _controller()
    ctl.play(load_clip())
    ctl.enter_drive(ctl.estops)
    bus.alert = {12}
    _run(ctl, clock, 1)
    assert ctl.state is S.HARDWARE_ERROR and "servo 12: hardware error" in ctl.fault
    ctl.recover(ctl.estops)
    assert ("reboot", 12) in bus.log and ctl.state is S.RUNNING


def test_emergency_stop_ends_the_stream_and_cancels_a_later_switch():
    ctl, bus, clock = _controller()
    ctl.play(load_clip())
    token = ctl.estops
    ctl.enter_drive(token)
    _run(ctl, clock, 3)
    assert ctl.emergency_stop() == []
    assert bus.log[-1] == ("torque_off_all",) and not bus.torque.any()
    n = len(bus.log)
    _run(ctl, clock, 3)
    assert len(bus.log) == n and ctl.state is S.ESTOP and ctl.mode is Mode.OFF
    with pytest.raises(HardwareError, match="cancelled by an emergency stop"):
        ctl.enter_drive(token)  # asked for before the stop
    assert not bus.torque.any()
    ctl.recover(ctl.estops)
    assert (ctl.mode, ctl.state) == (Mode.OFF, S.IDLE)


def test_an_internal_error_is_a_fault_not_a_crash():
    ctl, bus, clock = _controller()
    ctl.play(load_clip())
    ctl.enter_drive(ctl.estops)

    def broken(*a):
        raise ZeroDivisionError("boom")

    bus.write_goals = broken
    _run(ctl, clock, 1)
    assert ctl.state is S.FAULT and "internal error in the bus loop" in ctl.fault
    assert bus.log[-1] == ("release",)


def test_off_applies_on_exit():
    ctl, bus, clock = _controller()
    ctl.play(load_clip())
    ctl.enter_drive(ctl.estops)
    _run(ctl, clock, 2)
    ctl.enter_off(apply_exit=True)
    assert (ctl.mode, ctl.state) == (Mode.OFF, S.IDLE) and not bus.torque.any()
    ctl, bus, clock = _controller(on_exit="hold")
    ctl.play(load_clip())
    ctl.enter_drive(ctl.estops)
    _run(ctl, clock, 2)
    ctl.enter_off(apply_exit=True)
    assert bus.torque.all()
