"""The arm host: the bus loop in its own process, and the client that talks to it.

A renderer in the same interpreter stalls a bus thread (every long frame holds the GIL), so
the viewer, `twin drive`, `mirror`, `record` and the demo run the HardwareSystem (sampling
of the clock-driven target, joint mapping, safety, the bus) in a child process, the arm
host, and talk to it through a small typed channel:

- in, on a multiprocessing pipe: commands (Cmd: start, mode, recover, emergency stop,
  stop, bind a skeleton) answered by id, and what drive plays (a clip with its playhead,
  speed and loop, sent once per clip version, or a pose target), not answered;
- out, in shared memory written after every cycle under a sequence lock: mode, state,
  fault text, cycle counts and rates, goals, present positions, tracking error, and a ring
  of the last cycles (what a recorder needs, per cycle).

Both processes read time.perf_counter (CLOCK_MONOTONIC, one clock for the whole machine),
so a clip's playhead published by one is the same instant in the other.

The host owns the port, the limits, the watchdog and on_exit: when its parent disappears
(the pipe reaches end of file, or the parent's pid changes) it applies on_exit and ends;
Ctrl-C reaches the parent only (the host ignores SIGINT; the parent's emergency stop goes
through the channel). SIGTERM to the host is the same as its parent disappearing.

ArmHostClient has HardwareSystem's interface (start, stop, set_mode, emergency_stop,
recover, play, set_pose, update as an ECS system at order 60, and the same attributes).
The in-process HardwareSystem stays for tests and the library API.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from multiprocessing import shared_memory
from multiprocessing.connection import Connection

import numpy as np

from twin.animation.clip import Clip
from twin.animation.skeleton import Pose, Skeleton
from twin.errors import HardwareError
from twin.exit_guard import exit_guard
from twin.hardware.config import ArmConfig
from twin.hardware.drive.controller import Source
from twin.hardware.drive.realtime import Scheduling, check_realtime, parse_realtime
from twin.hardware.drive.states import DriveState, Mode, parse_mode
from twin.hardware.dxl import port_lock
from twin.hardware.dxl.port_lock import command_line

RING = 1024  # cycles kept for a recorder between two reads
FAULT_BYTES = 4096
START_TIMEOUT_S = 60.0  # a spawned interpreter imports numpy and the SDK (slow when loaded)
_STATES = list(DriveState)
_MODES = list(Mode)


class Cmd(Enum):
    START = "start"  # open, check the servos, start the loop (payload: mode)
    MODE = "mode"  # payload: Mode
    RECOVER = "recover"
    ESTOP = "estop"  # answered with the ids not confirmed off
    STOP = "stop"  # on_exit, close, end the host
    BIND = "bind"  # payload: Skeleton
    PLAY = "play"  # payload: Play (answered: a clip the rig cannot play is refused)


@dataclass(frozen=True)
class Play:
    """Drive plays a clip by clock time. clip is None when the host has this key's clip."""

    key: tuple[int, int]  # (id of the clip in the caller, its version)
    clip: Clip | None
    wall: float
    playhead: float
    speed: float
    playing: bool
    loop: str
    expires: bool  # subject to the watchdog (the ECS republishes every frame)


@dataclass(frozen=True)
class PoseTarget:
    """Drive moves toward this pose (subject to the watchdog)."""

    wall: float
    rotations: np.ndarray  # (J, 4) x, y, z, w
    translations: np.ndarray  # (J, 3)
    scales: np.ndarray  # (J, 3)


@dataclass(frozen=True)
class Request:
    id: int
    cmd: Cmd
    payload: object = None


@dataclass(frozen=True)
class Reply:
    id: int
    ok: bool
    result: object = None  # the result, or the exception


@dataclass(frozen=True)
class HostSpec:
    config: ArmConfig
    skeleton: Skeleton | None
    port: str
    baudrate: int
    rate_hz: float
    latency_ms: float | None
    parent_pid: int
    parent_command: str  # the parent as a user names it ('twin drive'): the port lock's owner
    shm_name: str
    realtime: str  # bus.realtime: auto, on, off (twin.hardware.drive.realtime)


# ---------------------------------------------------------------------- shared status


class StatusBlock:
    """Views into the shared memory both sides map (the host writes, the client reads)."""

    # header slots (float64)
    SEQ, CYCLES, HZ, AVG_HZ, LAST_S, STATE, MODE, ANIM_T, HEAD, FAULT_LEN = range(10)
    MEASURED, GOOD, GOOD_S = range(10, 13)
    HEADER = 16
    # ring row: these, then goals, present positions, ok (n each)
    R_CYCLE, R_ANIM_T, R_STATE, R_END, R_PLAYING, R_DUE, R_START = range(7)
    ROW = 7

    def __init__(self, shm: shared_memory.SharedMemory, n: int):
        self.shm = shm
        self.n = n
        buf = shm.buf
        h = self.HEADER
        self.header = np.ndarray((h,), np.float64, buf, 0)
        off = h * 8
        self.now = np.ndarray((4, n), np.float64, buf, off)  # goal, present, ok, error
        off += 4 * n * 8
        self.ring = np.ndarray((RING, self.ROW + 3 * n), np.float64, buf, off)
        off += RING * (self.ROW + 3 * n) * 8
        self.fault = np.ndarray((FAULT_BYTES,), np.uint8, buf, off)

    @staticmethod
    def size(n: int) -> int:
        return (StatusBlock.HEADER + 4 * n + RING * (StatusBlock.ROW + 3 * n)) * 8 + FAULT_BYTES

    # writer side
    def write(self, hw, record: bool) -> None:
        h = self.header
        h[self.SEQ] += 1  # odd: being written
        h[self.CYCLES] = hw.cycles
        h[self.HZ] = hw.cycle_hz
        h[self.AVG_HZ] = hw.average_hz
        h[self.LAST_S] = hw.last_cycle_s
        h[self.STATE] = _STATES.index(hw.state)
        h[self.MODE] = _MODES.index(hw.mode)
        t = hw.animation_time
        h[self.ANIM_T] = np.nan if t is None else t
        h[self.MEASURED] = hw.measured_ticks is not None
        h[self.GOOD] = hw.good_cycles
        h[self.GOOD_S] = hw.good_span_s
        self.now[0] = hw.goal_ticks
        self.now[1] = hw.present_ticks
        self.now[2] = hw.present_ok
        self.now[3] = hw.tracking_error_deg
        text = (hw.fault or "").encode()[:FAULT_BYTES]
        self.fault[: len(text)] = np.frombuffer(text, np.uint8)
        h[self.FAULT_LEN] = len(text) if hw.fault is not None else -1
        if record:
            k = int(h[self.HEAD]) % RING
            n, r = self.n, self.ROW
            row = self.ring[k]
            row[self.R_CYCLE] = hw.cycles
            row[self.R_ANIM_T] = h[self.ANIM_T]
            row[self.R_STATE] = h[self.STATE]
            row[self.R_END] = hw.last_cycle_at
            row[self.R_PLAYING] = hw.playing
            due = hw.last_cycle_due
            row[self.R_DUE] = np.nan if due is None else due
            row[self.R_START] = hw.last_cycle_started_at
            row[r : r + n] = hw.goal_ticks
            row[r + n : r + 2 * n] = hw.present_ticks
            row[r + 2 * n :] = hw.present_ok
            h[self.HEAD] += 1
        h[self.SEQ] += 1  # even: consistent

    # reader side
    def read(self, since: int | None = None):
        """(header, now, fault, ring rows after head `since` or None), copied consistently."""
        while True:
            s1 = self.header[self.SEQ]
            if s1 % 2:
                time.sleep(0)
                continue
            header = self.header.copy()
            now = self.now.copy()
            length = int(header[self.FAULT_LEN])
            fault = bytes(self.fault[:length]).decode(errors="replace") if length >= 0 else None
            rows = None
            if since is not None:
                head = int(header[self.HEAD])
                rows = self.ring[np.arange(max(since, head - RING), head) % RING]
            if self.header[self.SEQ] == s1:
                return header, now, fault, rows


# ---------------------------------------------------------------------- the host process


def host_main(conn, spec: HostSpec) -> None:
    """Entry of the arm host process."""
    from multiprocessing import resource_tracker

    from twin.hardware.ecs_adapter import HardwareSystem

    shm = shared_memory.SharedMemory(name=spec.shm_name)
    resource_tracker.unregister(shm._name, "shared_memory")  # the parent's to unlink
    try:
        scheduling = check_realtime(spec.realtime)  # for the bus thread
    except HardwareError as exc:  # bus.realtime = on, refused
        conn.send(Reply(0, False, exc))
        shm.close()
        return
    port_lock.OWNER = (spec.parent_pid, spec.parent_command)
    block = StatusBlock(shm, len(spec.config.joints))
    hw = HardwareSystem(
        spec.config,
        spec.skeleton,
        port=spec.port,
        baudrate=spec.baudrate,
        rate_hz=spec.rate_hz,
        latency_ms=spec.latency_ms,
        realtime_priority=scheduling.priority,
    )
    send_lock = threading.Lock()
    write_lock = threading.Lock()
    clips: dict[tuple[int, int], Clip] = {}
    done = threading.Event()

    def publish(record: bool = False) -> None:
        with write_lock:
            block.write(hw, record)

    hw.on_cycle = lambda h: publish(record=True)

    def reply(req: Request, ok: bool, result=None) -> None:
        with send_lock:
            try:
                conn.send(Reply(req.id, ok, result))
            except (OSError, EOFError):
                done.set()

    def run(req: Request) -> None:
        try:
            result = execute(req)
        except BaseException as exc:  # handed to the caller
            publish()
            reply(req, False, _portable(exc))
            return
        publish()
        reply(req, True, result)

    def execute(req: Request):
        cmd, p = req.cmd, req.payload
        if cmd is Cmd.START:
            hw.start(p)
        elif cmd is Cmd.MODE:
            hw.set_mode(p)
        elif cmd is Cmd.RECOVER:
            hw.recover()
        elif cmd is Cmd.BIND:
            hw.bind(p)
        elif cmd is Cmd.PLAY:
            clip = _clip_for(clips, p)
            hw.play(clip, p.playhead, p.speed, p.loop)
        elif cmd is Cmd.STOP:
            unconfirmed = hw.stop()
            done.set()
            return unconfirmed, hw.exit_action
        return None

    def set_source(msg) -> None:
        if isinstance(msg, PoseTarget):
            pose = Pose(msg.translations, msg.rotations, msg.scales)
            hw.controller.source = Source(msg.wall, pose=pose, expires=True)
        else:
            clip = _clip_for(clips, msg)
            hw.controller.source = Source(
                msg.wall, clip, msg.playhead, msg.speed, msg.playing, msg.loop, msg.expires
            )

    worker = _SerialExecutor(run)

    def watch_parent() -> None:
        while not done.wait(0.2):
            if os.getppid() != spec.parent_pid:
                done.set()

    threading.Thread(target=watch_parent, name="twin-host-parent", daemon=True).start()
    publish()
    with send_lock:
        conn.send(Reply(0, True, scheduling))  # ready

    def listen() -> None:
        while not done.is_set():
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                break  # the parent is gone
            if isinstance(msg, Request):
                if msg.cmd is Cmd.ESTOP:
                    # at once, beside a command in progress (which it cancels)
                    try:
                        hw.bus.open()  # (a start still under way may not have opened it)
                    except Exception:
                        pass
                    unconfirmed = hw.emergency_stop()
                    publish()
                    reply(msg, True, unconfirmed)
                else:
                    worker.submit(msg)
            else:
                try:
                    set_source(msg)
                except Exception:  # a malformed target holds, as a stale one would
                    pass
        done.set()

    threading.Thread(target=listen, name="twin-host-channel", daemon=True).start()
    try:
        # SIGTERM / SIGHUP end the host as its parent's end would: on_exit (SIGINT stays
        # ignored: it is the parent's emergency stop)
        with exit_guard():
            while not done.wait(0.5):  # (a timeout, so the signal handler gets to run)
                pass
    except KeyboardInterrupt:
        pass
    finally:
        hw.stop()  # on_exit (no-op when already stopped)
        publish()
        worker.close()
        try:
            shm.close()
        except BufferError:  # views still mapped: the process ends anyway
            pass


def _portable(exc: BaseException) -> BaseException:
    """exc if it survives pickling (its class rebuilt from its args), else a HardwareError
    with its message (the caller gets the words either way)."""
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return HardwareError(str(exc))


def _clip_for(clips: dict, msg: Play) -> Clip:
    if msg.clip is not None:
        for key in [k for k in clips if k[0] == msg.key[0]]:
            del clips[key]  # an older version of this clip
        clips[msg.key] = msg.clip
    try:
        return clips[msg.key]
    except KeyError:
        raise HardwareError("arm host: a clip was referred to before it was sent") from None


class _SerialExecutor:
    """Runs requests one after another on a thread of their own (the channel's thread stays
    free for an emergency stop)."""

    def __init__(self, run: Callable[[Request], None]):
        import queue

        self._q: queue.Queue = queue.Queue()
        self._run = run
        self._thread = threading.Thread(target=self._loop, name="twin-host-commands", daemon=True)
        self._thread.start()

    def submit(self, req: Request) -> None:
        self._q.put(req)

    def close(self) -> None:
        self._q.put(None)

    def _loop(self) -> None:
        while (req := self._q.get()) is not None:
            self._run(req)


# ---------------------------------------------------------------------- the client


@dataclass
class CycleRecord:
    """One cycle as a recorder (on_cycle) sees it in the caller's process."""

    cycles: int
    animation_time: float | None
    state: DriveState
    last_cycle_at: float  # clock time the cycle ended (the same clock in both processes)
    playing: bool  # its goals came from a clip that runs (not paused)
    last_cycle_due: float | None  # when it was scheduled to start (None at rate 0)
    last_cycle_started_at: float  # when it started (its sync write went out right after)
    goal_ticks: np.ndarray
    present_ticks: np.ndarray
    present_ok: np.ndarray
    joint_map: object


class ArmHostClient:
    """HardwareSystem's interface, served by an arm host process. See the module docstring."""

    order = 60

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
        rig=None,
        clock: Callable[[], float] = time.perf_counter,
    ):
        from twin.hardware.drive.controller import DriveController
        from twin.hardware.dxl.bus import DynamixelBus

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
        # for names in messages only: the port is the host's
        self.bus = DynamixelBus(self.port, self.baudrate, config.servo_ids, config.joint_names)
        # the local side of the joint map and the limiter's numbers (no bus traffic)
        self._local = DriveController(config, self.bus, self.rate_hz, skeleton, clock)
        self.on_cycle: Callable[[CycleRecord], None] | None = None
        self._proc = None
        self._conn = None
        self._sock = None
        self._shm: shared_memory.SharedMemory | None = None
        self._block: StatusBlock | None = None
        self._next_id = 1
        self._waiting: dict[int, list] = {}
        self._lock = threading.Lock()  # sends and the reply table
        self._receiver: threading.Thread | None = None
        self._seen = 0  # ring head already handed to on_cycle
        self._last = None  # (header, now, fault) of the latest read
        self._sent_clip: tuple[int, int] | None = None
        self._measured_cache: tuple[np.ndarray, Pose] | None = None
        self._bound_skeleton = skeleton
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
            self._local.skeleton,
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
        # main module): python -m twin.hardware.host.host, the channel on an inherited socket.
        # In a session of its own: where the kernel groups tasks by session (autogroup),
        # the host gets its fair share against the caller's whole group, not against each
        # of a renderer's threads, and is woken on time without any privilege; and the
        # terminal's signals reach the caller only, which tells the host (or ends, which
        # the host sees).
        cmd = [sys.executable, "-m", "twin.hardware.host.host", str(theirs.fileno())]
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
        self._receiver = threading.Thread(target=self._receive, name="twin-host-replies")
        self._receiver.daemon = True
        self._receiver.start()

    def _receive(self) -> None:
        conn = self._conn
        while True:
            try:
                rep = conn.recv()
            except (EOFError, OSError):
                break
            with self._lock:
                slot = self._waiting.pop(rep.id, None)
            if slot is not None:
                slot[1] = rep
                slot[0].set()
        with self._lock:  # the host is gone: nobody answers what is still waiting
            for slot in self._waiting.values():
                slot[0].set()
            self._waiting.clear()

    def _request(self, cmd: Cmd, payload=None, timeout: float = 30.0):
        if not self.running:
            raise HardwareError(f"{self.bus.where()}: the arm host is not running")
        done = threading.Event()
        slot = [done, None]
        with self._lock:
            rid = self._next_id
            self._next_id += 1
            self._waiting[rid] = slot
            self._conn.send(Request(rid, cmd, payload))
        if not done.wait(timeout):
            with self._lock:
                self._waiting.pop(rid, None)
            raise HardwareError(f"{self.bus.where()}: the arm host did not respond")
        rep = slot[1]
        if rep is None:
            raise HardwareError(f"{self.bus.where()}: the arm host ended")
        if not rep.ok:
            raise rep.result
        return rep.result

    def _post(self, msg) -> None:
        if not self.running:
            return
        with self._lock:
            try:
                self._conn.send(msg)
            except (OSError, EOFError):
                pass

    def _kill(self) -> None:
        if self.running:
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
        if self._receiver is not None:
            self._receiver.join(5)
            self._receiver = None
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

    def bind(self, skeleton: Skeleton) -> None:
        self._local.bind(skeleton)
        self._bound_skeleton = skeleton
        self._measured_cache = None
        if self.running:
            self._request(Cmd.BIND, skeleton)

    def play(self, clip: Clip, playhead: float = 0.0, speed: float = 1.0, loop: str = "repeat"):
        """Drive a clip by clock time (no watchdog); a clip the rig cannot play raises."""
        self._local.play(clip, playhead, speed, loop)  # refuses other joints here
        self._request(Cmd.PLAY, self._play_msg(self._local.source))

    def set_pose(self, pose: Pose) -> None:
        self._post(self._pose_msg(self.clock(), pose))

    def _play_msg(self, src: Source) -> Play:
        key = (id(src.clip), src.clip.version)
        clip = None if key == self._sent_clip else src.clip
        self._sent_clip = key
        return Play(
            key, clip, src.wall, src.playhead, src.speed, src.playing, src.loop, src.expires
        )

    @staticmethod
    def _pose_msg(wall: float, pose: Pose) -> PoseTarget:
        return PoseTarget(wall, pose.rotations.copy(), pose.translations.copy(), pose.scales.copy())

    def update(self, world, dt: float) -> None:
        """ECS hook (order 60): publish the rig's animation to the host; in mirror, pose the
        rig from the measurement; hand finished cycles to on_cycle."""
        from twin.hardware.ecs_adapter import publish_rig

        source = publish_rig(self, world)
        if source is not None:
            if source.clip is not None:
                self._post(self._play_msg(source))
            else:
                self._post(self._pose_msg(source.wall, source.pose))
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
        b, n, r = StatusBlock, len(self.joint_names), StatusBlock.ROW
        for row in status[3]:
            t, due = row[b.R_ANIM_T], row[b.R_DUE]
            self.on_cycle(
                CycleRecord(
                    int(row[b.R_CYCLE]),
                    None if np.isnan(t) else float(t),
                    _STATES[int(row[b.R_STATE])],
                    float(row[b.R_END]),
                    bool(row[b.R_PLAYING]),
                    None if np.isnan(due) else float(due),
                    float(row[b.R_START]),
                    row[r : r + n].astype(np.int64),
                    row[r + n : r + 2 * n].astype(np.int64),
                    row[r + 2 * n :].astype(bool),
                    self.joint_map,
                )
            )
        self._seen = int(status[0][StatusBlock.HEAD])

    # ------------------------------------------------------------------ views

    def _read_status(self, rows: bool = False):
        if self._block is None:
            return self._last
        self._last = self._block.read(self._seen if rows else None)
        return self._last

    def _status(self):
        status = self._read_status()
        if status is None:
            raise HardwareError("the arm host has not started")
        return status

    @property
    def mode(self) -> Mode:
        status = self._read_status()
        return Mode.OFF if status is None else _MODES[int(status[0][StatusBlock.MODE])]

    @property
    def state(self) -> DriveState:
        status = self._read_status()
        return DriveState.IDLE if status is None else _STATES[int(status[0][StatusBlock.STATE])]

    @property
    def fault(self) -> str | None:
        status = self._read_status()
        return None if status is None else status[2]

    @property
    def cycles(self) -> int:
        status = self._read_status()
        return 0 if status is None else int(status[0][StatusBlock.CYCLES])

    @property
    def cycle_hz(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.HZ])

    @property
    def good_cycles(self) -> int:
        """Cycles every servo answered."""
        status = self._read_status()
        return 0 if status is None else int(status[0][StatusBlock.GOOD])

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.GOOD_S])

    @property
    def average_hz(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.AVG_HZ])

    @property
    def last_cycle_s(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.LAST_S])

    @property
    def animation_time(self) -> float | None:
        status = self._read_status()
        t = np.nan if status is None else status[0][StatusBlock.ANIM_T]
        return None if np.isnan(t) else float(t)

    def _now_row(self, k: int) -> np.ndarray:
        status = self._read_status()
        if status is None:
            return np.zeros(len(self.joint_names))
        return status[1][k]

    @property
    def goal_ticks(self) -> np.ndarray:
        return self._now_row(0).astype(np.int64)

    @property
    def present_ticks(self) -> np.ndarray:
        return self._now_row(1).astype(np.int64)

    @property
    def present_ok(self) -> np.ndarray:
        return self._now_row(2).astype(bool)

    @property
    def tracking_error_deg(self) -> np.ndarray:
        return self._now_row(3).copy()

    @property
    def skeleton(self) -> Skeleton | None:
        return self._local.skeleton

    @property
    def joint_map(self):
        return self._local.joint_map

    @property
    def limiter(self):
        return self._local.limiter

    @property
    def measured_ticks(self) -> np.ndarray | None:
        status = self._read_status()
        if status is None or not status[0][StatusBlock.MEASURED]:
            return None
        return status[1][1].astype(np.int64)

    @property
    def measured_values(self) -> np.ndarray | None:
        ticks = self.measured_ticks
        if ticks is None or self.joint_map is None:
            return None
        return self.joint_map.values_from_ticks(ticks)

    @property
    def measured_pose(self) -> Pose | None:
        ticks = self.measured_ticks
        if ticks is None or self.joint_map is None:
            return None
        cache = self._measured_cache
        if cache is not None and np.array_equal(cache[0], ticks):
            return cache[1]
        pose = self.joint_map.pose_from_ticks(ticks)
        self._measured_cache = (ticks, pose)
        return pose


def make_hardware(config: ArmConfig, skeleton=None, *, process: bool | None = None, **kwargs):
    """The arm's hardware system: served by an arm host process (process=True, what the
    commands use) or a HardwareSystem in this process (tests, the library API). With
    process=None the host is used unless a simulator serves the port from a thread of this
    process (tests): its replies are timed by its own clock, which only this process has."""
    if process is None:
        server = sys.modules.get("twin.hardware.sim.server")
        port = kwargs.get("port") or config.port
        process = server is None or server.reply_clock_for(str(port)) is None
    if process:
        return ArmHostClient(config, skeleton, **kwargs)
    from twin.hardware.ecs_adapter import HardwareSystem

    kwargs.pop("realtime", None)  # the caller's own scheduling is not ours to change
    return HardwareSystem(config, skeleton, **kwargs)


def main(argv: list[str] | None = None) -> None:
    """python -m twin.hardware.host.host FD: serve the arm for the parent on socket FD."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    fd = int((argv if argv is not None else sys.argv[1:])[0])
    conn = Connection(fd)
    try:
        spec = conn.recv()
    except EOFError:
        return
    host_main(conn, spec)


if __name__ == "__main__":
    # run as the package's module, so the channel's classes pickle under their own name
    from twin.hardware.host.host import main as host_module_main

    host_module_main()
