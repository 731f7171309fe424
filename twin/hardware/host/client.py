"""The parent side of the arm host: ArmHostClient, and make_hardware that picks it.

ArmHostClient has HardwareSystem's interface (start, stop, set_mode, emergency_stop,
recover, play, set_pose, update as an ECS system at order 60, and the same attributes):
it spawns the host (twin.hardware.host.server) in a fresh interpreter, sends it requests
on the channel (twin.hardware.host.channel) and reads its status block
(twin.hardware.host.status). The in-process HardwareSystem stays for tests and the
library API.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from multiprocessing import shared_memory
from multiprocessing.connection import Connection

import numpy as np

from twin.animation.clip import Clip
from twin.animation.skeleton import Pose, Skeleton
from twin.ecs import Entity, World
from twin.ecs.stages import SystemStage
from twin.errors import HardwareError
from twin.hardware.config import ArmConfig
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.measured import MeasuredState, tracking_error
from twin.hardware.drive.playback import Playback, Source
from twin.hardware.drive.safety import GoalLimiter
from twin.hardware.drive.states import Mode, parse_mode
from twin.hardware.dxl.link import PortNames
from twin.hardware.dxl.port import served_port_factory
from twin.hardware.dxl.port_lock import command_line
from twin.hardware.ecs_adapter import HardwareSystem, publish_rig
from twin.hardware.host.channel import START_TIMEOUT_S, Cmd, HostLink, HostSpec, Play, PoseTarget
from twin.hardware.host.status import (
    MODES,
    STATES,
    CycleRecord,
    HostStatusView,
    StatusBlock,
    cycle_records,
)
from twin.hardware.realtime import Scheduling, parse_realtime


class ArmHostClient(HostStatusView):
    """HardwareSystem's interface, served by an arm host process. See the module docstring."""

    order = SystemStage.DEVICES

    def __init__(
        self,
        config: ArmConfig,
        skeleton: Skeleton | None = None,
        *,
        port: str | None = None,
        baudrate: int | None = None,
        rate_hz: float | None = None,
        latency_ms: float | None = None,
        realtime: str | None = None,
        rig: Entity | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ):
        self.config = config
        self.port = port or config.port
        self.baudrate = int(baudrate or config.baudrate)
        self.rate_hz = float(config.rate_hz if rate_hz is None else rate_hz)
        if self.rate_hz < 0:
            raise HardwareError(f"rate must be ≥ 0 Hz (0 = as fast as possible), got {rate_hz}")
        self.latency_ms = latency_ms
        self.realtime = parse_realtime(config.realtime if realtime is None else realtime)
        self.scheduling: Scheduling | None = None  # what the host got (set when it started)
        self.clock = clock
        self.rig = rig
        self.joint_names = config.joint_names
        # names in messages only: the port is the host's
        self.bus = PortNames(self.port, self.baudrate, config.servo_ids, config.joint_names)
        # this side's joint map, limiter numbers and clip check (no bus traffic)
        self._playback = Playback(config, GoalLimiter(config.arrays), self.rate_hz, True)
        if skeleton is not None:
            self._playback.bind(skeleton)
        self._measured = MeasuredState()
        self.on_cycle: Callable[[CycleRecord], None] | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._conn: Connection | None = None
        self._sock: socket.socket | None = None
        self._shm: shared_memory.SharedMemory | None = None
        self._block: StatusBlock | None = None
        self._link: HostLink | None = None
        self._seen = 0  # ring head already handed to on_cycle
        self._last = None  # (header, now, fault) of the latest read
        self._sent_clip: tuple[int, int] | None = None
        self.exit_unconfirmed: list[int] | None = None  # set when on_exit was applied
        self.exit_action = "torque off"  # what on_exit did, in words

    # ------------------------------------------------------------------ process

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def _spawn(self) -> None:
        n = len(self.config.joints)
        self._shm = shared_memory.SharedMemory(create=True, size=StatusBlock.size(n))
        self._block = StatusBlock(self._shm, n)
        self._block.header[:] = 0
        self._block.header[StatusBlock.FAULT_LEN] = -1
        ours, theirs = socket.socketpair()
        spec = HostSpec(
            self.config,
            self._playback.skeleton,
            self.port,
            self.baudrate,
            self.rate_hz,
            self.latency_ms,
            os.getpid(),
            command_line(),
            self._shm.name,
            self.realtime,
        )
        # a fresh interpreter (not multiprocessing's spawn, which re-imports the caller's
        # main module): python -m twin.hardware.host, the channel on an inherited socket.
        # In a session of its own: where the kernel groups tasks by session (autogroup),
        # the host gets its fair share against the caller's whole group, not against each
        # of a renderer's threads, and is woken on time without any privilege; and the
        # terminal's signals reach the caller only, which tells the host (or ends, which
        # the host sees).
        cmd = [sys.executable, "-m", "twin.hardware.host", str(theirs.fileno())]
        self._proc = subprocess.Popen(
            cmd, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, start_new_session=True
        )
        theirs.close()
        self._sock = ours
        conn = self._conn = Connection(os.dup(ours.fileno()))
        conn.send(spec)
        if not conn.poll(START_TIMEOUT_S):
            self._kill()
            raise HardwareError("arm host process did not start")
        try:
            ready = conn.recv()
        except BaseException:
            self._kill()
            raise HardwareError("arm host process exited during start") from None
        if not ready.ok:
            self._kill()
            raise ready.result
        self.scheduling = ready.result
        self._link = HostLink(conn)

    def _request(self, cmd: Cmd, payload=None, timeout: float = 30.0):
        if not self.running:
            raise HardwareError(f"{self.bus.where()}: the arm host is not running")
        assert self._link is not None, "a running host's link is set at its start"
        return self._link.request(cmd, payload, timeout, self.bus.where())

    def _post(self, msg) -> None:
        if self.running:
            assert self._link is not None, "a running host's link is set at its start"
            self._link.post(msg)

    def _kill(self) -> None:
        if self.running:
            assert self._proc is not None, "running means the process is there"
            self._proc.terminate()
            self._proc.wait(5)
        self._cleanup()

    def _cleanup(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        if self._link is not None:
            self._link.join(5)
            self._link = None
        self._proc = None
        if self._shm is not None:
            self._last = self._read_status()  # the final status stays readable
            self._block = None
            try:
                self._shm.close()
            except BufferError:  # a view handed out earlier is still alive
                pass
            self._shm.unlink()
            self._shm = None

    def start(self, mode: str = "off") -> ArmHostClient:
        """Start the arm host: it opens the port, checks every servo, starts the loop."""
        if self.running:
            self.set_mode(mode)
            return self
        self._spawn()
        try:
            self._request(Cmd.START, "off")
        except KeyboardInterrupt:
            raise  # the host stays up for the emergency stop that follows
        except BaseException:
            self.stop()
            raise
        if mode != "off":
            self.set_mode(mode)
        return self

    def stop(self) -> list[int] | None:
        """on_exit in the host, then the host ends. Returns the ids that did not confirm
        on_exit (also kept as exit_unconfirmed), or None when nothing was streaming."""
        if self.running:
            assert self._proc is not None, "running means the process is there"
            try:
                self.exit_unconfirmed, self.exit_action = self._request(Cmd.STOP, timeout=10.0)
            except HardwareError:
                self.exit_unconfirmed = list(self.config.servo_ids)  # unknown: say so
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.terminate()
                self._proc.wait(5)
        if self._proc is not None or self._shm is not None:
            self._cleanup()
        return self.exit_unconfirmed

    def __enter__(self) -> ArmHostClient:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ commands

    def set_mode(self, mode: str) -> None:
        self._request(Cmd.MODE, parse_mode(mode).value)

    def emergency_stop(self) -> list[int]:
        """Torque off on every servo now, through the channel (from any thread)."""
        if not self.running:
            return list(self.config.servo_ids)
        try:
            return self._request(Cmd.ESTOP, timeout=10.0)
        except HardwareError:
            return list(self.config.servo_ids)

    def recover(self) -> None:
        self._request(Cmd.RECOVER, timeout=30.0)

    def servo_name(self, servo_id: int | None) -> str:
        """ "servo 11 (base_yaw)", as messages name it."""
        return self.bus.servo(servo_id)

    def bind(self, skeleton: Skeleton) -> None:
        self._playback.bind(skeleton)
        if self.running:
            self._request(Cmd.BIND, skeleton)

    def play(self, clip: Clip, playhead: float = 0.0, speed: float = 1.0, loop: str = "repeat"):
        """Drive a clip by clock time (no watchdog); a clip the rig cannot play raises."""
        self._playback.check_clip(clip)  # refuses other joints here
        source = Source(self.clock(), clip, playhead, speed, True, loop, expires=False)
        self._request(Cmd.PLAY, self._play_msg(source))

    def set_pose(self, pose: Pose) -> None:
        self._post(PoseTarget.of(self.clock(), pose))

    def _play_msg(self, src: Source) -> Play:
        assert src.clip is not None, "a Play message is for a clip source"
        key = (id(src.clip), src.clip.version)
        clip = None if key == self._sent_clip else src.clip
        self._sent_clip = key
        return Play(
            key, clip, src.wall, src.playhead, src.speed, src.playing, src.loop, src.expires
        )

    def update(self, world: World, dt: float) -> None:
        """ECS hook (order 60): publish the rig's animation to the host; in mirror, pose the
        rig from the measurement; hand finished cycles to on_cycle."""
        source = publish_rig(self, world)
        if source is not None:
            if source.clip is not None:
                self._post(self._play_msg(source))
            else:
                assert source.pose is not None, "a source without a clip carries a pose"
                self._post(PoseTarget.of(source.wall, source.pose))
        self.poll()

    def poll(self) -> None:
        """Hand the cycles finished since the last call to on_cycle (if set)."""
        status = self._read_status(rows=self.on_cycle is not None)
        if status is None or status[3] is None:
            if status is not None:
                self._seen = int(status[0][StatusBlock.HEAD])
            return
        if self.on_cycle is None:
            self._seen = int(status[0][StatusBlock.HEAD])
            return
        for record in cycle_records(status[3], len(self.joint_names), self.joint_map):
            self.on_cycle(record)
        self._seen = int(status[0][StatusBlock.HEAD])

    @property
    def skeleton(self) -> Skeleton | None:
        return self._playback.skeleton

    @property
    def joint_map(self) -> JointMap | None:
        return self._playback.joint_map

    @property
    def limiter(self) -> GoalLimiter:
        return self._playback.limiter

    @property
    def measured(self) -> MeasuredState:
        """The latest reading the host wrote (stored here when it is a new one)."""
        ticks = self.measured_ticks
        if ticks is not None:
            last = self._measured.ticks
            if last is None or not np.array_equal(last, ticks):
                self._measured.store(ticks)
        return self._measured

    @property
    def measured_values(self) -> np.ndarray | None:
        return self.measured.values(self.joint_map)

    @property
    def measured_pose(self) -> Pose | None:
        return self.measured.pose(self.joint_map)

    @property
    def tracking_error(self) -> np.ndarray:
        """Goal − present per joint in joint units (rad or m); nan where unknown."""
        status = self._read_status()
        if status is None:
            return np.full(len(self.joint_names), np.nan)
        header, now = status[0], status[1]
        mode, state = MODES[int(header[StatusBlock.MODE])], STATES[int(header[StatusBlock.STATE])]
        streaming = mode is Mode.DRIVE and state.streaming
        return tracking_error(self.joint_map, now[0], now[1], now[2].astype(bool), streaming)


def make_hardware(
    config: ArmConfig,
    skeleton: Skeleton | None = None,
    *,
    process: bool | None = None,
    **kwargs,
) -> HardwareSystem | ArmHostClient:
    """The arm's hardware system: served by an arm host process (process=True, what the
    commands use) or a HardwareSystem in this process (tests, the library API). With
    process=None the host is used unless a simulator serves the port from a thread of this
    process (tests): its replies are timed by its own clock, which only this process has."""
    if process is None:
        port = kwargs.get("port") or config.port
        process = served_port_factory(str(port)) is None
    if process:
        return ArmHostClient(config, skeleton, **kwargs)
    kwargs.pop("realtime", None)  # the caller's own scheduling is not ours to change
    return HardwareSystem(config, skeleton, **kwargs)
