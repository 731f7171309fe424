"""The control cycle's own packets: the prebuilt Sync Write, Sync Read and Fast Sync Read
written straight to the port and their replies collected with blocking reads, against the
simulated bus on a pseudo-terminal (virtual clock) and the e-Manual's examples."""

from __future__ import annotations

import numpy as np
import pytest

from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p
from twin.hardware.dxl.bus import BusError, DynamixelBus
from twin.hardware.dxl.sync_read import FastSyncRead, SyncRead
from twin.hardware.sim import HW_OVERLOAD, SimBusServer, make_bus
from twin.hardware.sim.clock import VirtualClock

IDS = [11, 12, 13, 14, 15]
CORRUPT = "corrupt reply (bad CRC or truncated packet)"
TIMEOUT = "no reply (timeout)"

# e-Manual, Protocol 2.0, Fast Sync Read: Present Position (132, 4 bytes) of ids 3, 7, 4
EMANUAL_REQUEST = bytes.fromhex("ffff fd00 fe0a 008a 8400 0400 0307 04 20f2")
EMANUAL_REPLY = bytes.fromhex(
    "ffff fd00 fe19 0055 0003 a600 0000 8408 0007 1f08 0000 16ca 0004 ff03 0000 d19e"
)


@pytest.fixture
def sim():
    bus = make_bus(IDS, models={14: "XL430-W250"}, clock=VirtualClock())
    with SimBusServer(bus) as server:
        server.bus.log_instructions = True
        yield server


@pytest.fixture
def bus(sim):
    with DynamixelBus(sim.device, 1_000_000, IDS, latency_ms=8, port_factory=sim.port_factory) as b:
        b.check_servos()
        b.configure()  # Return Delay Time 0
        sim.bus.instructions.clear()
        yield b


def _spread(sim, ticks) -> None:
    for sid, t in zip(IDS, ticks, strict=True):
        sim.bus.set_position(sid, t)


def _reads(sim) -> list[int]:
    """The position reads the simulator heard, in order."""
    reads = (p.SYNC_READ, p.FAST_SYNC_READ)
    return [x.instruction for x in sim.bus.instructions if x.instruction in reads]


def test_fast_and_plain_sync_read_give_the_same_positions(sim, bus):
    assert bus.read_mode == "fast sync read"
    _spread(sim, [100, 1024, 2048, 3071, 4095])
    fast = bus.read_positions()
    bus.fast_sync_read = False
    plain = bus.read_positions()
    assert _reads(sim) == [p.FAST_SYNC_READ, p.SYNC_READ]
    assert fast.all_ok and plain.all_ok
    assert fast.ticks.tolist() == plain.ticks.tolist() == [100, 1024, 2048, 3071, 4095]
    assert fast.ticks.tolist() == [sim.bus.get(s, "Present Position") for s in IDS]


def test_goals_go_out_in_one_sync_write_the_servos_take(sim, bus):
    goals = np.array([2100, 2000, 2048, 1900, 2300])
    bus.write_goals(goals)
    assert [(x.instruction, x.id) for x in sim.bus.instructions] == [(p.SYNC_WRITE, p.BROADCAST_ID)]
    assert [sim.bus.get(s, "Goal Position") for s in IDS] == goals.tolist()


def test_the_cycle_takes_the_wire_time_of_its_bytes_on_the_virtual_clock(sim, bus):
    """Blocking reads keep the virtual clock's determinism: a cycle takes exactly its bytes'
    wire time at 1 Mbps (Return Delay Time 0), a silent bus exactly the reply timeout."""
    goals = bus.read_positions_strict()
    for fast, reply in ((True, 8 + 8 * len(IDS)), (False, 15 * len(IDS))):
        bus.fast_sync_read = fast
        t0 = sim.clock()
        bus.write_goals(goals)
        assert bus.read_positions().all_ok
        wire = (14 + 5 * len(IDS)) + (14 + len(IDS)) + reply
        assert sim.clock() - t0 == pytest.approx(wire * 10 / 1_000_000)
    sim.bus.unplug_all()
    t0 = sim.clock()
    res = bus.read_positions()
    assert not res.ok.any() and set(res.reasons.values()) == {TIMEOUT}
    # the port's reply timeout from the request: the replies' wire time + 2 × 8 ms + 2 ms
    assert sim.clock() - t0 == pytest.approx(75 * 10e-6 + 0.018, abs=1e-6)


def test_a_servo_whose_firmware_lacks_fast_sync_read_keeps_the_bus_on_sync_read(sim, bus):
    sim.bus.set(13, "Firmware Version", ct.FAST_SYNC_READ_FIRMWARE_X430 - 1)  # v44
    bus.check_servos()
    assert bus.read_mode == "sync read"
    assert bus.read_positions().all_ok
    assert _reads(sim) == [p.SYNC_READ]
    # its firmware would not answer a fast read: the chain stays silent
    bus.fast_sync_read = True
    assert not bus.read_positions().ok.any()
    sim.bus.set(13, "Firmware Version", ct.FAST_SYNC_READ_FIRMWARE_X430)
    bus.check_servos()
    assert bus.read_mode == "fast sync read"


def test_a_corrupt_fast_reply_loses_the_servos_from_the_damage_on(sim, bus):
    _spread(sim, [1000, 1100, 1200, 1300, 1400])
    sim.bus.corrupt_replies(count=1)  # the last byte: only the last block's CRC fails
    res = bus.read_positions()
    assert res.ok.tolist() == [True, True, True, True, False]
    assert res.reasons == {15: CORRUPT}
    assert res.ticks[:4].tolist() == [1000, 1100, 1200, 1300]
    # one byte inside servo 13's data: its CRC and every later one cover it
    assert bus.read_mode == "sync read" and bus.read_positions().all_ok
    sim.bus.corrupt_replies(count=1, at=8 + 2 * 8 + 3)
    assert bus.read_mode == "fast sync read"
    res = bus.read_positions()
    assert res.ok.tolist() == [True, True, False, False, False]
    assert res.reasons == dict.fromkeys([13, 14, 15], CORRUPT)


def test_a_failed_fast_read_is_followed_by_a_plain_one_that_names_the_servo(sim, bus):
    sim.bus.unplug(13)
    first = bus.read_positions()  # a silent servo breaks the whole chain's reply
    assert not first.ok.any() and set(first.reasons.values()) == {TIMEOUT}
    assert bus.read_mode == "sync read"
    for _ in range(2):
        res = bus.read_positions()
        assert res.ok.tolist() == [True, True, False, True, True]
        assert res.reasons == {13: TIMEOUT}
    sim.bus.plug(13)
    assert bus.read_positions().all_ok
    assert bus.read_mode == "fast sync read"
    assert _reads(sim) == [p.FAST_SYNC_READ] + [p.SYNC_READ] * 3


def test_a_dropped_request_is_a_timeout_of_every_servo_in_both_modes(sim, bus):
    for fast in (True, False):
        bus.fast_sync_read = fast
        sim.bus.drop_requests(count=1)
        res = bus.read_positions()
        assert not res.ok.any()
        assert res.reasons == dict.fromkeys(IDS, TIMEOUT)
        assert bus.read_positions().all_ok


def test_a_corrupt_plain_reply_takes_no_other_servo_with_it(sim, bus):
    bus.fast_sync_read = False
    sim.bus.corrupt_replies(count=1)
    res = bus.read_positions()
    assert res.ok.tolist() == [False, True, True, True, True]
    assert res.reasons == {11: CORRUPT}
    sim.bus.garbage_before_replies(1)  # noise before a good reply is skipped
    assert bus.read_positions().all_ok


def test_an_alert_bit_comes_through_in_both_modes(sim, bus):
    sim.bus.set_hardware_error(12, HW_OVERLOAD)
    for fast in (True, False):
        bus.fast_sync_read = fast
        res = bus.read_positions()
        assert res.alerts == [12] and res.ok.all() and not res.errors
        assert bus.read_mode == ("fast sync read" if fast else "sync read")


def test_receive_without_a_request_and_a_busy_port_are_errors(sim, bus):
    with pytest.raises(BusError, match="no sync read request"):
        bus.receive_positions()
    bus.request_positions()
    with pytest.raises(BusError, match="sync write of goals: port busy"):
        bus.write_goals(np.full(len(IDS), 2048))


def test_a_vanished_device_is_a_bus_error_mid_cycle(sim, bus):
    bus.request_positions()
    sim.close()  # the adapter is pulled while the replies are awaited
    with pytest.raises(BusError) as info:
        bus.receive_positions()
    assert info.value.servo_id is None and info.value.reason == "device disconnected"


def test_fast_status_blocks_of_the_emanual_example():
    assert p.encode_sync_read(132, 4, [3, 7, 4], fast=True) == EMANUAL_REQUEST
    blocks = p.fast_status_blocks(EMANUAL_REPLY, 4)
    assert [(sid, err, int.from_bytes(d, "little")) for sid, err, d in blocks] == [
        (3, 0, 166),
        (7, 0, 2079),
        (4, 0, 1023),
    ]
    damaged = bytearray(EMANUAL_REPLY)
    damaged[18] ^= 0x01  # inside id 7's data
    assert [sid for sid, _, _ in p.fast_status_blocks(damaged, 4)] == [3]


def test_a_truncated_fast_reply_keeps_the_blocks_that_came_whole():
    read = FastSyncRead(132, 4, [3, 7, 4])
    read.begin()
    assert not read.feed(b"\x00\x55" + EMANUAL_REPLY[:20])  # noise, then a cut-off reply
    read.end()
    assert read.ok == [True, False, False] and read.garbled
    read.begin()
    assert read.feed(EMANUAL_REPLY[:9]) is False
    assert read.feed(EMANUAL_REPLY[9:]) is True
    read.end()
    assert read.all_ok and not read.garbled
    assert np.frombuffer(read.data, "<i4").tolist() == [166, 2079, 1023]
    read.begin()
    read.end()  # nothing came at all: silence, not damage
    assert read.ok == [False] * 3 and not read.garbled


def test_a_plain_reply_cut_short_or_noise_alone_is_damage_not_silence():
    read = SyncRead(132, 4, [3, 7])
    reply = p.encode_status(3, 0, (166).to_bytes(4, "little"))
    read.begin()
    read.feed(reply + p.encode_status(7, 0, bytes(4))[:6])
    read.end()
    assert read.ok == [True, False] and read.garbled
    read.begin()
    read.feed(reply + b"\x13\x37")
    read.end()
    assert read.ok == [True, False] and read.garbled
    read.begin()
    read.feed(b"\x13\x37" + reply)  # noise before a good reply: the other one is silent
    read.end()
    assert read.ok == [True, False] and not read.garbled


def test_a_late_reply_of_the_other_kind_is_stale_not_damage():
    """After a fast read timed out, its reply may land in the plain read that follows (and
    a plain one in a fast read): a whole, valid packet that answers no servo of this
    request leaves the servos silent, not corrupt."""
    plain = SyncRead(132, 4, [3, 7, 4])
    plain.begin()
    plain.feed(EMANUAL_REPLY)
    plain.end()
    assert plain.ok == [False] * 3 and not plain.garbled
    fast = FastSyncRead(132, 4, [3, 7, 4])
    fast.begin()
    fast.feed(p.encode_status(3, 0, (166).to_bytes(4, "little")))
    fast.end()
    assert fast.ok == [False] * 3 and not fast.garbled


def test_noise_before_a_fast_reply_is_skipped(sim, bus):
    sim.bus.garbage_before_replies(1)
    assert bus.read_positions().all_ok
    assert bus.read_mode == "fast sync read"
