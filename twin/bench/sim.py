"""Figures of the simulated servos: what a control tick costs, and what an SDK round trip
on the virtual clock costs on the wall, each beside its reference from the same run.

- ``sim.servo_tick_us``: one 1 ms control tick of a moving XM430-W350 (controller + motor);
  ``sim.servos_per_core_realtime`` = 1000 µs / that: how many servos one core keeps in real
  time (the servo's own tick is the reference).
- ``sim.ping_virtual_wall_us``: wall time of one dynamixel-sdk ping on the virtual clock
  (lockstep with the server thread); ``sim.ping_wall_clock_us`` the same ping on the wall
  clock server in the same run; ``sim.ping_virtual_s_us`` the virtual time the ping takes
  (its bytes on the wire at 1 Mbps and the Return Delay Time of 0).
- ``sim.drive_cycle_us``: CPU time of the simulated chain (five XM430-W350 with torque on,
  no pseudo-terminal) to parse and answer one drive cycle: a Sync Write of goals and a Fast
  Sync Read of present positions, the clock moving by a 4 Mbps cycle; ``sim.drive_cycles_per_s``
  = 1 s / that, the most cycles the simulator can serve on a core of its own, against the
  wire limit of the same cycle at 4 Mbps, ``sim.wire_limit_hz_4mbps``.
"""

from __future__ import annotations

import time


def _tick_us(quick: bool) -> float:
    from twin.hardware.sim import SimServo, VirtualClock

    clock = VirtualClock()
    servo = SimServo(1, clock=clock)
    errors = [
        servo.write(11, b"\x04", clock()),  # extended position: a goal many turns away
        servo.write(64, b"\x01", clock()),
        servo.write(112, (100).to_bytes(4, "little"), clock()),  # a profiled move: no rest
        servo.write(116, (1_000_000).to_bytes(4, "little", signed=True), clock()),
    ]
    if any(errors):
        raise RuntimeError(f"sim bench: the servo refused its set-up ({errors})")
    ticks = 500 if quick else 3000
    t0 = time.perf_counter()
    clock.advance(ticks / 1000.0)
    servo.sync()
    return (time.perf_counter() - t0) / ticks * 1e6


def _ping_us(virtual: bool, n: int) -> tuple[float, float]:
    from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

    from twin.hardware.sim import SimBusServer, VirtualClock, make_bus

    clock = VirtualClock() if virtual else None
    with SimBusServer(make_bus((1,), clock=clock, return_delay=0)) as sim:
        port = sim.port_handler() if virtual else PortHandler(sim.device)
        port.openPort()
        port.setBaudRate(1_000_000)
        ph = PacketHandler(2.0)
        ph.ping(port, 1)
        v0 = sim.clock()
        t0 = time.perf_counter()
        for _ in range(n):
            if ph.ping(port, 1)[1] != COMM_SUCCESS:
                raise RuntimeError("sim bench: a ping failed")
        wall = (time.perf_counter() - t0) / n * 1e6
        virtual_us = (sim.clock() - v0) / n * 1e6 if virtual else 0.0
        port.closePort()
    return wall, virtual_us


def _drive_cycle_us(quick: bool) -> tuple[float, float]:
    """(CPU µs the simulator takes per drive cycle, the wire limit of that cycle at 4 Mbps)."""
    from twin.hardware.dxl import packet as p
    from twin.hardware.dxl.bus import bus_limit_hz
    from twin.hardware.dxl.control_table import ITEM
    from twin.hardware.sim import VirtualClock, make_bus

    ids = (11, 12, 13, 14, 15)
    clock = VirtualClock()
    bus = make_bus(ids, clock=clock, return_delay=0)
    for sid in ids:
        bus.set(sid, "Torque Enable", 1)
    goal, present = ITEM["Goal Position"], ITEM["Present Position"]
    goals = p.SyncWrite(goal.address, goal.size, ids)
    request = p.encode_sync_read(present.address, present.size, ids, fast=True)
    wire_hz = bus_limit_hz(len(ids), 4_000_000, fast=True)
    parser = p.PacketParser()
    n = 500 if quick else 3000
    t0 = time.process_time()
    for k in range(n):
        clock.advance(1.0 / wire_hz)
        for item in parser.feed(goals.build([2048 + k % 64] * len(ids)) + request):
            if not bus.handle(item) and item.instruction == p.FAST_SYNC_READ:
                raise RuntimeError("sim bench: the chain did not answer a fast sync read")
    return (time.process_time() - t0) / n * 1e6, wire_hz


def run(quick: bool = False) -> dict[str, float]:
    tick = _tick_us(quick)
    cycle_us, wire_hz = _drive_cycle_us(quick)
    n = 50 if quick else 300
    virtual_wall, virtual_s = _ping_us(True, n)
    wall_clock, _ = _ping_us(False, n)
    return {
        "sim.servo_tick_us": tick,
        "sim.servos_per_core_realtime": 1000.0 / tick,
        "sim.ping_virtual_wall_us": virtual_wall,
        "sim.ping_wall_clock_us": wall_clock,
        "sim.ping_virtual_s_us": virtual_s,
        "sim.drive_cycle_us": cycle_us,
        "sim.drive_cycles_per_s": 1e6 / cycle_us,
        "sim.wire_limit_hz_4mbps": wire_hz,
    }
