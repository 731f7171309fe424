"""Bus benchmarks: full drive cycles per second against the wire-time limit.

The default arm (five XM430-W350) and the default clip are driven as fast as the
bus allows (HardwareSystem with rate 0: sample the clip, map, limit, one sync
write of goals, one sync read of present positions) against a simulated servo
chain in a separate process, with timing true to the baud rate. References,
measured or computed in the same run:

- hw.bus_limit_hz_*: the wire-time limit for the same bytes, baud / (10 bits ×
  ((14 + 5n) + (14 + n) + 15n) bytes);
- hw.plain_sdk_hz_1mbps: a bare dynamixel-sdk loop (GroupSyncWrite.txPacket +
  GroupSyncRead.txRxPacket, fixed goals, nothing else) on the same simulator."""

from __future__ import annotations

import statistics
import time


def _drive_hz(config, skeleton, clip, baud: int, seconds: float) -> float:
    from twin.hardware.sim import SimBusProcess
    from twin.hardware.system import HardwareSystem

    models = {j.servo_id: j.model for j in config.joints}
    with SimBusProcess(config.servo_ids, models=models, baudrate=baud, true_timing=True) as sim:
        hw = HardwareSystem(config, skeleton, port=sim.device, baudrate=baud, rate_hz=0)
        try:
            hw.start()
            hw.play(clip)
            hw.set_mode("drive")
            time.sleep(0.5)  # warm up
            rates = []
            for _ in range(3):
                c0, t0 = hw.cycles, time.perf_counter()
                time.sleep(seconds / 3)
                rates.append((hw.cycles - c0) / (time.perf_counter() - t0))
            if hw.state != "running":
                raise RuntimeError(f"the drive loop stopped: {hw.fault}")
        finally:
            hw.stop()
    return statistics.median(rates)


def _plain_sdk_hz(ids, baud: int, seconds: float) -> float:
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler

    from twin.hardware.bus import _Port
    from twin.hardware.sim import SimBusProcess

    with SimBusProcess(ids, baudrate=baud, true_timing=True, return_delay=0) as sim:
        port = _Port(sim.device, 16.0)
        port.baudrate = baud
        port.setBaudRate(baud)
        ph = PacketHandler(2.0)
        gsw = GroupSyncWrite(port, ph, 116, 4)
        gsr = GroupSyncRead(port, ph, 132, 4)
        for i in ids:
            gsw.addParam(i, [0, 8, 0, 0])
            gsr.addParam(i)
        try:
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                gsw.txPacket()
                if gsr.txRxPacket() != COMM_SUCCESS:
                    raise RuntimeError("plain SDK loop: a sync read failed")
                n += 1
            return n / (time.perf_counter() - t0)
        finally:
            port.closePort()


def run(quick: bool = False) -> dict[str, float]:
    from twin.animation.clipfile import load_clip
    from twin.assets import load_model
    from twin.hardware.bus import bus_limit_hz
    from twin.hardware.config import load_config

    config = load_config()
    skeleton = load_model().skeleton
    clip = load_clip()
    n = len(config.joints)
    seconds = 0.6 if quick else 3.0
    out: dict[str, float] = {}
    for baud, key in ((1_000_000, "1mbps"), (4_000_000, "4mbps")):
        out[f"hw.drive_hz_{key}"] = _drive_hz(config, skeleton, clip, baud, seconds)
        out[f"hw.bus_limit_hz_{key}"] = bus_limit_hz(n, baud)
    out["hw.plain_sdk_hz_1mbps"] = _plain_sdk_hz(config.servo_ids, 1_000_000, seconds / 2)
    out["hw.bus_efficiency_1mbps"] = out["hw.drive_hz_1mbps"] / out["hw.bus_limit_hz_1mbps"]
    return out
