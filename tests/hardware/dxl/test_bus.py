"""The bus layer over the real dynamixel-sdk and a pseudo-terminal served by the simulator."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from twin.errors import HardwareError
from twin.hardware.dxl import packet as p
from twin.hardware.dxl.bus import (
    BusError,
    DynamixelBus,
    ServoHardwareError,
    bus_limit_hz,
    cycle_bytes,
    hardware_error_words,
)
from twin.hardware.dxl.control_table import ITEM
from twin.hardware.sim import HW_OVERHEATING, HW_OVERLOAD, SimBusServer, make_bus
from twin.hardware.sim.clock import VirtualClock

IDS = [11, 12, 13, 14, 15]
NAMES = ["base_yaw", "shoulder", "elbow", "wrist", "gripper"]


@pytest.fixture
def sim():
    # a virtual clock: replies and timeouts take wire time, not machine time (see sim.port)
    bus = make_bus(IDS, models={14: "XL430-W250"}, clock=VirtualClock())
    with SimBusServer(bus) as server:
        yield server


@pytest.fixture
def bus(sim):
    with DynamixelBus(
        sim.device, 1_000_000, IDS, names=NAMES, latency_ms=8, port_factory=sim.port_factory
    ) as b:
        yield b


def test_scan_lists_model_and_firmware(bus):
    found = bus.scan()
    assert [s.servo_id for s in found] == IDS
    assert [s.model_name for s in found] == ["XM430-W350"] * 3 + ["XL430-W250", "XM430-W350"]
    assert found[0].model_number == 1020 and found[3].model_number == 1060
    assert all(s.firmware > 0 for s in found)
    assert [s.servo_id for s in bus.scan(ids=[11, 12, 99])] == [11, 12]


def test_check_servos_names_model_mismatch_and_missing(sim, bus):
    with pytest.raises(HardwareError, match=r"servo 14 \(wrist\) is a XL430-W250 \(model 1060\), "
                       r"the config says XM430-W350"):  # fmt: skip
        bus.check_servos([1020] * 5)
    sim.bus.unplug(12)
    with pytest.raises(
        HardwareError,
        match=r"servo 12 \(shoulder\) did not answer \(6 tries each\); the others did",
    ):
        bus.check_servos()
    sim.bus.unplug_all()
    with pytest.raises(HardwareError) as info:
        bus.check_servos()
    assert "no servo answers (expected ids 11, 12, 13, 14, 15; 6 tries each)" in str(info.value)
    assert f"port {sim.device} at 1000000 baud" in str(info.value)


def test_configure_sets_return_delay_zero_and_position_mode(sim, bus):
    for sid in IDS:
        assert sim.bus.get(sid, "Return Delay Time") == 250  # factory: 500 µs per servo
    sim.bus.set(12, "Torque Enable", 1)  # EEPROM is writable only with torque off
    sim.bus.set(13, "Operating Mode", 1)
    bus.configure()
    assert bus.sync_read(ITEM["Return Delay Time"]) == dict.fromkeys(IDS, 0)
    assert bus.sync_read(ITEM["Operating Mode"]) == dict.fromkeys(IDS, 3)
    assert sim.bus.get(12, "Return Delay Time") == 0


def test_status_errors_are_checked_and_worded(sim, bus):
    bus.set_torque(True, [11])
    with pytest.raises(
        BusError, match=r"servo 11 \(base_yaw\): write Operating Mode \(11\): access error"
    ):
        bus.write(11, ITEM["Operating Mode"], 4)  # EEPROM with torque on
    with pytest.raises(
        BusError, match=r"servo 11 \(base_yaw\): write Torque Enable \(64\): data range"
    ):
        bus.write(11, ITEM["Torque Enable"], 7)


def test_one_sync_write_and_one_sync_read_per_cycle(sim, bus):
    bus.configure()
    bus.set_torque(True)
    sim.bus.log_instructions = True
    sim.bus.instructions.clear()
    goals = np.array([2100, 2000, 2048, 1900, 2300])
    for _ in range(10):
        bus.write_goals(goals)
        res = bus.read_positions()
        assert res.all_ok
    kinds = [pk.instruction for pk in sim.bus.instructions]
    assert kinds == [p.SYNC_WRITE, p.SYNC_READ] * 10
    assert [sim.bus.get(s, "Goal Position") for s in IDS] == goals.tolist()


def test_hardware_error_in_words_and_reboot_clears_it(sim, bus):
    sim.bus.set_hardware_error(13, HW_OVERLOAD | HW_OVERHEATING)
    res = bus.read_positions()
    assert res.alerts == [13] and res.ok.all()
    with pytest.raises(ServoHardwareError) as info:
        bus.read_positions_strict()
    assert str(info.value) == (
        "servo 13 (elbow): hardware error: overheating, overload (the load exceeds the servo's "
        "torque)"
    )
    assert info.value.bits == HW_OVERLOAD | HW_OVERHEATING
    bus.reboot(13)
    deadline = time.monotonic() + 2
    while True:
        try:
            bus.ping(13)
            break
        except BusError:
            assert time.monotonic() < deadline
    assert bus.hardware_error(13) == 0
    assert bus.read_positions().all_ok


def test_one_lost_reply_does_not_take_the_others(sim, bus):
    bus.read_positions()
    sim.bus.corrupt_replies(count=1)
    res = bus.read_positions()
    assert res.ok.tolist() == [False, True, True, True, True]
    assert res.reasons == {11: "corrupt reply (bad CRC or truncated packet)"}
    sim.bus.unplug(13)
    res = bus.read_positions()
    assert res.ok.tolist() == [True, True, False, True, True]
    assert "timeout" in res.reasons[13]


def test_emergency_torque_off_reaches_every_servo(sim, bus):
    bus.set_torque(True)
    assert bus.torque_off_all() == []
    assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def test_unreachable_ports_give_clear_errors():
    with pytest.raises(HardwareError, match=r"port /dev/ttyNOPE0: no such device\. Is the USB"):
        DynamixelBus("/dev/ttyNOPE0", 1_000_000, IDS).open()
    with pytest.raises(HardwareError, match="is not a DYNAMIXEL baud rate"):
        DynamixelBus("/dev/ttyNOPE0", 12345, IDS)


def test_permission_denied_is_explained():
    """A serial device the user may not open (a pty owned by root, mode 0600)."""
    master, slave = os.openpty()
    path = os.ttyname(slave)
    try:
        if os.geteuid() != 0:
            os.chmod(path, 0o000)
            with pytest.raises(HardwareError) as info:
                DynamixelBus(path, 1_000_000, [1]).open()
            message = str(info.value)
        else:
            # root may open anything: try it from a child that gave up root
            os.chmod(path, 0o600)
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # child: no pytest from here on, only os._exit
                try:
                    os.close(r)
                    os.setgid(65534)
                    os.setuid(65534)
                    try:
                        DynamixelBus(path, 1_000_000, [1]).open()
                        text = "opened"
                    except HardwareError as exc:
                        text = str(exc)
                    os.write(w, text.encode())
                finally:
                    os._exit(0)
            os.close(w)
            message = os.read(r, 4096).decode()
            os.close(r)
            os.waitpid(pid, 0)
        assert message.startswith(f"port {path}: permission denied. Add yourself to the group")
        assert "dialout" in message
    finally:
        os.close(master)
        os.close(slave)


def test_wire_time_limit():
    assert cycle_bytes(5) == 133
    assert bus_limit_hz(5, 1_000_000) == pytest.approx(1_000_000 / 1330)
    assert hardware_error_words(0x01 | 0x20) == (
        "input voltage out of range, overload (the load exceeds the servo's torque)"
    )


def test_emergency_torque_off_confirms_a_servo_that_reports_a_hardware_error(sim, bus):
    """An input-voltage alert does not shut the servo down (not in its Shutdown bits), so its
    torque stays on until told otherwise. If the one sync write misses it, the servo must be
    asked and told again like any other; its alert bit does not confirm anything."""
    from twin.hardware.sim import HW_INPUT_VOLTAGE

    bus.set_torque(True)
    sim.bus.set_hardware_error(15, HW_INPUT_VOLTAGE)
    assert sim.bus.servo(15).torque_enabled
    sim.bus.drop_requests(count=1)  # the sync write of Torque Enable = 0 is lost
    assert bus.torque_off_all() == []
    assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def test_a_path_that_is_not_a_serial_device_is_named_so(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("not a tty")
    with pytest.raises(HardwareError) as info:
        DynamixelBus(str(path), 1_000_000, IDS).open()
    assert str(info.value).startswith(f"port {path}: not a serial device")
    with pytest.raises(HardwareError, match=f"port {tmp_path}: is a directory"):
        DynamixelBus(str(tmp_path), 1_000_000, IDS).open()
