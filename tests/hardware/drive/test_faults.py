"""Injected faults end in the documented state with a clear message, never a crash, and
never a goal outside the limits."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.hardware.kit import CycleLog, omx_skeleton, wait_until
from twin.animation.clipfile import load_clip
from twin.errors import HardwareError
from twin.hardware.config import load_config
from twin.hardware.ecs_adapter import HardwareSystem
from twin.hardware.sim import HW_INPUT_VOLTAGE, HW_OVERLOAD

FAILURES = 3


def _system(sim) -> HardwareSystem:
    """The bundled arm's system on sim, faulting after FAILURES failed cycles."""
    config = load_config().replace(max_comm_failures=FAILURES)
    return HardwareSystem(
        config,
        omx_skeleton(),
        port=sim.device,
        rate_hz=200.0,
        latency_ms=8,
        reply_clock=sim.reply_clock,
    )


@pytest.fixture
def hw(sim):
    system = _system(sim)
    system.on_cycle = CycleLog()
    system.start()
    system.play(load_clip(), playhead=0.5)
    system.set_mode("drive")
    assert wait_until(lambda: len(system.on_cycle.goals) > 5)
    yield system
    system.stop()
    goals, _, _ = system.on_cycle.arrays()
    a = system.config.arrays
    assert np.all(goals >= a.tick_lo) and np.all(goals <= a.tick_hi), "a goal left the limits"


def _recovers(hw, sim):
    sim.bus.clear_faults()
    hw.recover()
    assert hw.state == "running" and hw.mode == "drive" and hw.fault is None
    n = hw.cycles
    assert wait_until(lambda: hw.cycles > n + 5)
    assert hw.state == "running"


def test_a_few_dropped_packets_are_ridden_out(hw, sim):
    sim.bus.drop_requests(count=FAILURES - 1)
    n = hw.cycles
    assert wait_until(lambda: hw.cycles > n + 10)
    assert hw.state == "running" and hw.fault is None


def test_dropped_packets_fault_after_n_cycles_and_recover(hw, sim):
    sim.bus.drop_requests(rate=1.0)
    assert wait_until(lambda: hw.state == "fault")
    assert hw.fault.startswith(f"communication fault after {FAILURES} consecutive failed cycles")
    assert "every servo" in hw.fault and "no reply (timeout)" in hw.fault
    n = sim.bus.counts["packets"]
    time.sleep(0.05)
    assert sim.bus.counts["packets"] == n  # streaming stopped
    _recovers(hw, sim)


def test_corrupt_crc_faults_naming_the_reason(hw, sim):
    sim.bus.corrupt_replies(rate=1.0)
    assert wait_until(lambda: hw.state == "fault")
    assert "corrupt reply (bad CRC or truncated packet)" in hw.fault
    _recovers(hw, sim)


def test_one_corrupt_reply_is_ridden_out(hw, sim):
    sim.bus.corrupt_replies(count=1)
    n = hw.cycles
    assert wait_until(lambda: hw.cycles > n + 10)
    assert hw.state == "running"


def test_short_delays_slow_but_long_delays_fault(hw, sim):
    sim.bus.delay_replies(0.002)  # well inside the reply timeout (2 × 8 ms + 2 ms)
    n = hw.cycles
    assert wait_until(lambda: hw.cycles > n + 10)
    assert hw.state == "running"
    sim.bus.delay_replies(0.05)  # beyond it
    assert wait_until(lambda: hw.state == "fault")
    assert "no reply (timeout)" in hw.fault
    _recovers(hw, sim)


def test_unplugged_servo_is_named(hw, sim):
    sim.bus.unplug(13)
    assert wait_until(lambda: hw.state == "fault")
    assert "servo 13 (elbow): no reply (timeout)" in hw.fault
    assert "servo 12" not in hw.fault
    # still unplugged: recovery fails with a clear message and stays in fault
    with pytest.raises(HardwareError, match=r"servo 13 \(elbow\) did not answer"):
        hw.recover()
    assert hw.state == "fault"
    sim.bus.plug(13)
    _recovers(hw, sim)


def test_hardware_error_stops_the_stream_in_words(hw, sim):
    sim.bus.set_hardware_error(12, HW_OVERLOAD)
    assert wait_until(lambda: hw.state == "hardware_error")
    assert hw.fault == (
        "servo 12 (shoulder): hardware error: overload (the load exceeds the servo's torque); "
        "streaming stopped"
    )
    n = sim.bus.counts["packets"]
    time.sleep(0.05)
    assert sim.bus.counts["packets"] == n
    hw.recover()  # reboots servo 12, ramps from present
    assert hw.state == "running" and sim.bus.servo(12).hardware_error == 0
    assert sim.bus.servo(12).torque_enabled


def test_input_voltage_error(hw, sim):
    sim.bus.set_hardware_error(15, HW_INPUT_VOLTAGE)
    assert wait_until(lambda: hw.state == "hardware_error")
    assert "servo 15 (gripper): hardware error: input voltage out of range" in hw.fault


def test_whole_bus_unplugged_then_the_device_vanishes(hw, sim):
    sim.bus.unplug_all()
    assert wait_until(lambda: hw.state == "fault")
    assert "every servo" in hw.fault
    sim.close()  # the adapter is pulled: the pty goes away
    with pytest.raises(HardwareError):
        hw.recover()
    assert hw.state == "fault"  # no crash; the thread is still alive
    assert hw.running


def test_torque_goes_off_on_exit_after_a_fault(sim):
    hw = _system(sim)
    hw.start()
    hw.play(load_clip())
    hw.set_mode("drive")
    sim.bus.unplug(14)
    assert wait_until(lambda: hw.state == "fault")
    assert all(sim.bus.servo(s).torque_enabled for s in (11, 12, 13, 15))
    hw.stop()
    assert not any(sim.bus.servo(s).torque_enabled for s in (11, 12, 13, 15))


def test_an_internal_error_mid_cycle_is_a_fault_that_recovers(hw, sim):
    """An unexpected error while the replies of a cycle are on the wire (here: a pose whose
    arrays hold None) is reported as a fault, and must not leave the port marked busy with
    unread replies: recovery pings the servos like after any other fault."""
    bad = hw.skeleton.rest_pose()
    bad.rotations = bad.rotations.astype(object)
    bad.rotations[1, 0] = None
    hw.set_pose(bad)
    assert wait_until(lambda: hw.state == "fault")
    assert "internal error in the bus loop" in hw.fault and "TypeError" in hw.fault
    hw.play(load_clip())
    _recovers(hw, sim)
