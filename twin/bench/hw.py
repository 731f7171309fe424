"""Bus benchmarks: the arm host's drive loop against the wire-time limit and bare
dynamixel-sdk, with the viewer drawing beside it, and the emergency stop.

Every figure runs against a simulated servo chain in a separate process, with timing true
to the baud rate (the default arm: five XM430-W350, the default clip). Figures and the
references measured or computed in the same run:

- hw.drive_hz_{1,4}mbps: full drive cycles per second of `twin drive --rate 0` (the arm
  host: sample the clip, map, limit, one sync write of goals, one sync read of present
  positions); references hw.bus_limit_hz_* (the wire: baud / (10 bits × ((14 + 5n) +
  (14 + n) + 15n) bytes)) and hw.plain_sdk_hz_* (a bare dynamixel-sdk loop:
  GroupSyncWrite.txPacket + GroupSyncRead.txRxPacket of fixed goals, nothing else);
  hw.fast_sync_read_share_* is the share of the drive's reads that went out as Fast Sync
  Read (the simulator's count), and hw.bus_limit_hz_*_fast_read the wire limit of a cycle
  whose read is one (replies 8 + 8n bytes instead of 15n);
- hw.bus_only_hz_{1,4}mbps: DynamixelBus alone (write_goals + read_positions of fixed
  goals, nothing else), what the bus layer and the simulator reach together: where it
  falls short of the wire limit, the simulator (or waking up for its replies) is the limit;
- hw.cycle_cpu_us: CPU time of the host process per cycle at rate 0, 1 Mbps; reference
  hw.plain_sdk_cycle_cpu_us, the bare loop's CPU time per cycle;
- hw.drive_hz_1mbps_with_render: cycles per second for a 100 Hz target while this process
  draws the arm headless as fast as it can (as the viewer does), with
  hw.cycle_jitter_p99_ms and hw.render_fps_beside_drive. The jitter is that of the cycle
  starts against their schedule (each cycle's sync write goes out right after its start):
  the 99th percentile of start − scheduled start, in ms (after an overrun, counted from
  the first slot the loop missed). The arm host runs with the config's bus.realtime
  (auto: real-time priority where the OS permits; hw.host_realtime says whether it got
  it, 1 or 0); the simulator asks for it too. References from the same run: the same
  with bus.realtime = off (hw.*_normal_priority: what a user without the privilege
  gets), and with the bus thread in the renderer's process (hw.*_in_process);
- hw.estop_ms: emergency stop through the channel, from the call until every servo
  confirmed torque off (median of several);
- hw.goal_compute_us: CPU time of one cycle's goal computation in the drive controller
  (the default clip straight to ticks, then the limiter); reference
  hw.goal_compute_pose_path_us, the same through the sampled pose (joint_value_clips
  off), interleaved in the same run.
"""

from __future__ import annotations

import os
import statistics
import time
from typing import TYPE_CHECKING, cast

import numpy as np

if TYPE_CHECKING:
    from twin.animation.clip import Clip
    from twin.animation.skeleton import Skeleton
    from twin.hardware.arm_config import ArmConfig
    from twin.hardware.dxl.servo_bus import ServoBus
    from twin.hardware.host import ArmHostClient
    from twin.hardware.sim import SimBusProcess


def _sim(config: ArmConfig, baud: int, realtime: bool = False) -> SimBusProcess:
    from twin.hardware.sim import SimBusProcess

    models = {j.servo_id: j.model for j in config.joints}
    return SimBusProcess(
        config.servo_ids, models=models, baudrate=baud, true_timing=True, realtime=realtime
    )


def _cpu_s(pid: int) -> float:
    """utime + stime of a process, seconds."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _host(
    config: ArmConfig, skeleton: Skeleton, device: str, baud: int, rate: float
) -> ArmHostClient:
    from twin.hardware.host import ArmHostClient

    return ArmHostClient(config, skeleton, port=device, baudrate=baud, rate_hz=rate)


def _fast_share(before: dict, after: dict) -> float:
    """Of the position reads between two simulator counts, the share that were fast."""
    fast = after.get("fast sync read", 0) - before.get("fast sync read", 0)
    plain = after.get("sync read", 0) - before.get("sync read", 0)
    return fast / max(fast + plain, 1)


def _drive_hz(
    config: ArmConfig, skeleton: Skeleton, clip: Clip, baud: int, seconds: float
) -> tuple[float, float, float]:
    """(cycles per second, host CPU µs per cycle, share of fast reads) at rate 0."""
    with _sim(config, baud) as sim:
        hw = _host(config, skeleton, sim.device, baud, 0)
        try:
            hw.start()
            hw.play(clip)
            hw.set_mode("drive")
            time.sleep(0.5)  # warm up
            assert hw._proc is not None, "a started host has its process"
            pid = hw._proc.pid
            c0, t0, cpu0, s0 = hw.cycles, time.perf_counter(), _cpu_s(pid), sim.call("stats")
            time.sleep(seconds)
            c1, t1, cpu1, s1 = hw.cycles, time.perf_counter(), _cpu_s(pid), sim.call("stats")
            if hw.state != "running":
                raise RuntimeError(f"the drive loop stopped: {hw.fault}")
        finally:
            hw.stop()
    n = max(c1 - c0, 1)
    return n / (t1 - t0), (cpu1 - cpu0) / n * 1e6, _fast_share(s0, s1)


def _bus_only_hz(config: ArmConfig, baud: int, seconds: float) -> float:
    """Cycles per second of DynamixelBus alone: fixed goals written, positions read."""
    from twin.hardware.dxl.bus import DynamixelBus

    with _sim(config, baud) as sim, DynamixelBus(sim.device, baud, config.servo_ids) as bus:
        bus.check_servos()
        bus.configure()  # Return Delay Time 0, as the drive has it
        goals = bus.read_positions_strict()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            bus.write_goals(goals)
            bus.read_positions()
            n += 1
        return n / (time.perf_counter() - t0)


def _plain_sdk(ids, baud: int, seconds: float) -> tuple[float, float]:
    """(cycles per second, CPU µs per cycle) of the bare SDK loop."""
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler

    from twin.hardware.dxl.port import BusPort as _Port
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
            n, failed, t0, cpu0 = 0, 0, time.perf_counter(), time.process_time()
            while time.perf_counter() - t0 < seconds:
                gsw.txPacket()
                if gsr.txRxPacket() != COMM_SUCCESS:
                    failed += 1  # (a loaded machine: the simulator was late) not counted
                    continue
                n += 1
            t1, cpu1 = time.perf_counter(), time.process_time()
            if n < 10 * max(failed, 1):
                raise RuntimeError(f"plain SDK loop: {failed} of {n + failed} sync reads failed")
            return n / (t1 - t0), (cpu1 - cpu0) / n * 1e6
        finally:
            port.closePort()


def _with_render(
    config: ArmConfig,
    skeleton: Skeleton,
    clip: Clip,
    seconds: float,
    process: bool,
    realtime: str = "auto",
) -> dict[str, float]:
    """A 100 Hz drive while this process renders the arm as fast as it can."""
    from twin.app import build_scene
    from twin.hardware.host import ArmHostClient, make_hardware
    from twin.render.headless import HeadlessRenderer

    scene = build_scene()
    renderer = HeadlessRenderer(size=(640, 480))
    scene.world.add_system(renderer.system)
    late: list[float] = []  # start − scheduled start of each cycle
    with _sim(config, 1_000_000, realtime=True) as sim:
        hw = make_hardware(
            config,
            skeleton,
            process=process,
            port=sim.device,
            baudrate=1_000_000,
            rate_hz=100,
            realtime=realtime,
        )
        hw.on_cycle = lambda h: late.append(h.last_cycle_started_at - h.last_cycle_due)
        try:
            hw.start()
            hw.play(clip)
            hw.set_mode("drive")
            frames, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < 0.3:  # warm up
                renderer.render(scene.world)
                if isinstance(hw, ArmHostClient):  # process=True: cycles come in by poll()
                    hw.poll()
            late.clear()
            c0, t0 = hw.cycles, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                renderer.render(scene.world)  # update (animation, transforms) + draw + read
                if isinstance(hw, ArmHostClient):
                    hw.poll()
                frames += 1
            c1, t1 = hw.cycles, time.perf_counter()
            if isinstance(hw, ArmHostClient):
                hw.poll()
            if hw.state != "running":
                raise RuntimeError(f"the drive loop stopped: {hw.fault}")
        finally:
            hw.stop()
            renderer.release()
    return {
        "hz": (c1 - c0) / (t1 - t0),
        "jitter_p99_ms": float(np.percentile(late, 99)) * 1e3 if late else float("nan"),
        "fps": frames / (t1 - t0),
        "realtime": float(hw.scheduling is not None and hw.scheduling.realtime),
    }


def _estop_ms(config: ArmConfig, skeleton: Skeleton, clip: Clip, repeats: int) -> float:
    times = []
    with _sim(config, 1_000_000) as sim:
        hw = _host(config, skeleton, sim.device, 1_000_000, 100)
        try:
            hw.start()
            hw.play(clip)
            for _ in range(repeats):
                hw.set_mode("drive")
                time.sleep(0.1)
                t0 = time.perf_counter()
                unconfirmed = hw.emergency_stop()
                times.append(time.perf_counter() - t0)
                if unconfirmed:
                    raise RuntimeError(f"emergency stop not confirmed by {unconfirmed}")
                hw.recover()
        finally:
            hw.stop()
    return statistics.median(times) * 1e3


def _goal_compute_us(
    config: ArmConfig, skeleton: Skeleton, clip: Clip, joint_value_clips: bool, cycles: int
) -> float:
    """CPU µs per call of the controller's goal computation, 1 ms cycles at rate 0 (the
    computation touches no bus: there is none)."""
    from twin.hardware.drive.controller import DriveController

    clock = [0.0]
    no_bus = cast("ServoBus", None)  # the goal computation never touches the bus
    ctl = DriveController(config, no_bus, 0, skeleton, lambda: clock[0], joint_value_clips)
    ctl.play(clip)
    ctl.limiter.reset(config.arrays.zero)
    cpu0 = time.process_time()
    for i in range(cycles):
        ctl._compute_goals(i * 1e-3, 1e-3)
    return (time.process_time() - cpu0) / cycles * 1e6


def run(quick: bool = False) -> dict[str, float]:
    from twin.animation.clipfile import load_clip
    from twin.assets import load_model
    from twin.hardware.config import load_config
    from twin.hardware.dxl.bus import bus_limit_hz

    config = load_config()
    skeleton = load_model().skeleton
    clip = load_clip()
    n = len(config.joints)
    seconds = 0.6 if quick else 3.0
    out: dict[str, float] = {}
    for baud, key in ((1_000_000, "1mbps"), (4_000_000, "4mbps")):
        hz, cpu, fast_share = _drive_hz(config, skeleton, clip, baud, seconds)
        out[f"hw.drive_hz_{key}"] = hz
        out[f"hw.fast_sync_read_share_{key}"] = fast_share
        out[f"hw.bus_limit_hz_{key}"] = bus_limit_hz(n, baud)
        out[f"hw.bus_limit_hz_{key}_fast_read"] = bus_limit_hz(n, baud, fast=True)
        out[f"hw.bus_only_hz_{key}"] = _bus_only_hz(config, baud, seconds / 2)
        plain_hz, plain_cpu = _plain_sdk(config.servo_ids, baud, seconds / 2)
        out[f"hw.plain_sdk_hz_{key}"] = plain_hz
        if key == "1mbps":
            out["hw.cycle_cpu_us"] = cpu
            out["hw.plain_sdk_cycle_cpu_us"] = plain_cpu
    out["hw.bus_efficiency_1mbps"] = out["hw.drive_hz_1mbps"] / out["hw.bus_limit_hz_1mbps"]
    out["hw.bus_efficiency_4mbps"] = out["hw.drive_hz_4mbps"] / out["hw.bus_limit_hz_4mbps"]
    out["hw.cycle_cpu_ratio_to_plain_sdk"] = (
        out["hw.cycle_cpu_us"] / out["hw.plain_sdk_cycle_cpu_us"]
    )
    for process, realtime, suffix in (
        (True, config.realtime, ""),
        (True, "off", "_normal_priority"),
        (False, "off", "_in_process"),
    ):
        r = _with_render(config, skeleton, clip, seconds, process, realtime)
        out[f"hw.drive_hz_1mbps_with_render{suffix}"] = r["hz"]
        out[f"hw.cycle_jitter_p99_ms{suffix}"] = r["jitter_p99_ms"]
        out[f"hw.render_fps_beside_drive{suffix}"] = r["fps"]
        if not suffix:
            out["hw.host_realtime"] = r["realtime"]
    out["hw.estop_ms"] = _estop_ms(config, skeleton, clip, 2 if quick else 5)
    direct, pose = [], []
    for _ in range(3 if quick else 7):  # interleaved: both see the same load
        direct.append(_goal_compute_us(config, skeleton, clip, True, 2000))
        pose.append(_goal_compute_us(config, skeleton, clip, False, 2000))
    out["hw.goal_compute_us"] = statistics.median(direct)
    out["hw.goal_compute_pose_path_us"] = statistics.median(pose)
    return out
