"""Serve a SimBus on a pseudo-terminal, so dynamixel-sdk opens it like /dev/ttyUSB0.

:class:`SimBusServer` runs the bus on a background thread of this process (for functional
tests). :class:`SimBusProcess` runs it in a child process: the SDK busy-waits on reads, and a
simulator sharing its GIL would distort every timing, so use the process for benchmarks.

With ``true_timing`` a reply appears only when it would have finished on a real wire:
request bytes and reply bytes at 10 bits each (8N1) at the baud rate, plus each servo's
Return Delay Time (2 µs a unit), one transfer after another on the shared half-duplex line.

With a :class:`~twin.hardware.sim.clock.VirtualClock` as the bus's clock the same times are
kept in virtual seconds instead of waited for: the clock moves by the bytes on the wire. A
:class:`~twin.hardware.sim.port.SimPortHandler` (``server.port_handler()``) then drives it: it
moves the clock on to the next reply, or to its own timeout when the wire is silent, so
dynamixel-sdk programs run deterministically however loaded the machine is. Without one
attached, the server moves the clock to the end of each transfer itself.

The host's baud rate is the terminal's speed (what pyserial set on the pseudo-terminal), read
before each packet: a servo answers only at its own rate. ``latency_s`` emulates the USB
adapter's latency timer (FTDI's default is 16 ms): replies wait in the adapter until that long
after the first of them began, as the adapter holds bytes until its timer runs out.
"""

from __future__ import annotations

import array
import fcntl
import heapq
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import termios
import threading
import time
import tty
from collections.abc import Callable, Iterable
from multiprocessing.connection import Connection

from twin.errors import HardwareError
from twin.hardware.drive.realtime import (
    SIM_PRIORITY,
    Scheduling,
    check_realtime,
    set_thread_priority,
)
from twin.hardware.dxl import packet as p
from twin.hardware.sim.bus import DEFAULT_BAUDRATE, DEFAULT_IDS, DEFAULT_MODEL, SimBus, make_bus
from twin.hardware.sim.clock import VirtualClock

PARTIAL_PACKET_TIMEOUT_S = 0.05  # a started packet whose bytes stop coming is dropped

# device -> reply_clock of the SimBusServer serving it in this process (DynamixelBus asks)
REPLY_CLOCKS: dict[str, Callable[[], float]] = {}


def reply_clock_for(device: str) -> Callable[[], float] | None:
    return REPLY_CLOCKS.get(device)


def open_pty() -> tuple[int, int, str]:
    """(master_fd, slave_fd, slave_path) of a new raw pseudo-terminal."""
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no CR/LF translation before the SDK configures it
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


def wire_time(n_bytes: int, baudrate: int) -> float:
    """Seconds ``n_bytes`` take on an 8N1 line (10 bits a byte)."""
    return n_bytes * 10.0 / baudrate


_TCGETS2 = 0x802C542A  # Linux: struct termios2, whose speeds hold any rate (BOTHER too)


def pty_baudrate(fd: int) -> int | None:
    """The output speed the other end set on a pseudo-terminal (None where unknown)."""
    buf = bytearray(44)
    try:
        fcntl.ioctl(fd, _TCGETS2, buf)
    except OSError:
        return None
    return struct.unpack_from("<I", buf, 40)[0] or None


class _Loop:
    """The serving loop: read requests, let the bus answer, write replies on time."""

    def __init__(
        self, bus: SimBus, master: int, true_timing: bool, spin: bool, latency_s: float = 0.0
    ):
        self.bus = bus
        self.master = master
        self.virtual = isinstance(bus.clock, VirtualClock)
        self.true_timing = true_timing or self.virtual
        self.spin = spin and not self.virtual  # busy-wait the last 200 µs (own process only)
        self.latency_s = float(latency_s)
        self.driven = False  # a SimPortHandler moves the virtual clock
        self.lock = threading.Lock()  # the loop's counters and queue, against a port handler
        self.wake_r, self.wake_w = os.pipe()
        os.set_blocking(self.wake_r, False)
        self.parser = p.PacketParser()
        self.queue: list[tuple[float, int, bytes]] = []  # (due time, seq, bytes)
        self.working = False  # between reading request bytes and scheduling their replies
        self.seq = 0
        self.wire_free = 0.0  # when the half-duplex line is idle again
        self.last_rx = 0.0
        self.last_rx_wall = 0.0
        self.bytes_in = 0
        self.bytes_out = 0

    def now(self) -> float:
        return self.bus.clock() if self.virtual else time.perf_counter()

    def _schedule(self, due: float, data: bytes) -> None:
        self.seq += 1
        heapq.heappush(self.queue, (due, self.seq, data))

    def on_bytes(self, data: bytes, now: float) -> None:
        self.last_rx_wall = now
        with self.lock:
            self._on_bytes(data, self.now() if self.virtual else now)

    def _on_bytes(self, data: bytes, now: float) -> None:
        self.bytes_in += len(data)
        self.last_rx = now
        host = pty_baudrate(self.master)
        if host is not None:
            self.bus.set_host_baudrate(host)
        baud = self.bus.baudrate
        for item in self.parser.feed(data):
            if self.true_timing:
                t = max(now, self.wire_free) + wire_time(item.size, baud)
            else:
                t = now
            burst = None
            for reply in self.bus.handle(item, now=t if self.virtual else None):
                if self.true_timing:
                    t += reply.gap_s
                    burst = t if burst is None else burst
                    t += wire_time(len(reply.data), baud)
                t += reply.extra_delay_s
                due = t
                if self.latency_s > 0:  # the adapter holds bytes until its timer runs out
                    due = max(t, (burst if burst is not None else t) + self.latency_s)
                self._schedule(due, reply.data)
            if self.true_timing:
                self.wire_free = t
            if self.virtual and not self.driven:
                self.bus.clock.advance_to(max(t, self.queue[-1][0] if self.queue else t))

    def wire_state(self) -> tuple[int, int, float | None]:
        """(bytes read from the host, bytes sent to it, due time of the next queued reply)."""
        with self.lock:
            return self.bytes_in, self.bytes_out, self.queue[0][0] if self.queue else None

    def wake(self) -> None:
        """Have the loop look at the (virtual) clock again."""
        try:
            os.write(self.wake_w, b"w")
        except BlockingIOError:
            pass

    def on_idle(self, now: float) -> None:
        if self.parser.pending and now - self.last_rx_wall > PARTIAL_PACKET_TIMEOUT_S:
            self.parser.expire()
            self.on_bytes(b"", now)

    def next_timeout(self, now: float) -> float | None:
        if self.queue and self.virtual:
            return 0.0 if self.queue[0][0] <= self.bus.clock() else None  # woken when due
        if self.queue:
            wait = self.queue[0][0] - now
            if self.spin:
                wait -= 200e-6
            return max(wait, 0.0)
        if self.parser.pending:
            return PARTIAL_PACKET_TIMEOUT_S
        return None

    def flush_due(self) -> None:
        if self.virtual:
            with self.lock:
                while self.queue and self.queue[0][0] <= self.bus.clock():
                    self._write(heapq.heappop(self.queue)[2])
            return
        while self.queue:
            due = self.queue[0][0]
            now = time.perf_counter()
            if due > now:
                if not self.spin or due - now > 250e-6:
                    return
                while time.perf_counter() < due:
                    pass
            _, _, data = heapq.heappop(self.queue)
            self._write(data)

    def owes(self, now: float) -> bool:
        """Request bytes not yet read, or a reply past its due time not yet written: the
        simulator is behind (its thread did not get the CPU), not silent."""
        if self.working:
            return True
        try:
            if self.queue and self.queue[0][0] <= now:
                return True
        except IndexError:  # emptied by the serving thread meanwhile
            pass
        buf = array.array("i", [0])
        try:
            fcntl.ioctl(self.master, termios.FIONREAD, buf)
        except OSError:
            return False
        return buf[0] > 0

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.master, view)
            except BlockingIOError:
                select.select([], [self.master], [], 0.01)
                continue
            self.bytes_out += n
            view = view[n:]

    def run(
        self,
        stop_fd: int,
        extra: dict[int, Callable[[], bool]] | None = None,
        until: float | None = None,
    ) -> None:
        """Serve until ``stop_fd`` is readable, an ``extra`` handler returns False, or the
        perf_counter time ``until`` passes."""
        extra = extra or {}
        fds = [self.master, stop_fd, self.wake_r, *extra]
        while True:
            now = time.perf_counter()
            if until is not None and now >= until:
                return
            timeout = self.next_timeout(now)
            if until is not None:
                timeout = min(timeout if timeout is not None else until - now, until - now)
            ready, _, _ = select.select(fds, [], [], timeout)
            now = time.perf_counter()
            if stop_fd in ready:
                return
            if self.wake_r in ready:
                try:
                    os.read(self.wake_r, 4096)
                except BlockingIOError:
                    pass
            for fd in ready:
                if fd in extra and not extra[fd]():
                    return
            if self.master in ready:
                self.working = True  # read but not yet answered: owes() stays true
                try:
                    data = os.read(self.master, 4096)
                except BlockingIOError:
                    data = b""
                except OSError:  # EIO: no slave open (cannot happen while we hold it)
                    data = b""
                if data:
                    self.on_bytes(data, now)
                self.working = False
            self.on_idle(now)
            self.flush_due()

    def close(self) -> None:
        for fd in (self.wake_r, self.wake_w):
            try:
                os.close(fd)
            except OSError:
                pass


class SimBusServer:
    """A SimBus served on a pty by a background thread. Use as a context manager.

    ``device`` is the path to hand to ``dynamixel_sdk.PortHandler``. ``bus`` is the live
    SimBus (shared with the thread; its methods are safe to call between transactions).
    """

    def __init__(
        self, bus: SimBus | None = None, *, true_timing: bool = False, latency_s: float = 0.0
    ):
        self.bus = bus if bus is not None else make_bus()
        self.true_timing = true_timing
        self.latency_s = latency_s
        self.device: str = ""
        self._master = self._slave = -1
        self._stop_r = self._stop_w = -1
        self._thread: threading.Thread | None = None
        self._loop: _Loop | None = None
        self._clock_lock = threading.Lock()
        self._clock_frozen_at = 0.0  # when the simulator fell behind (0: it is not)
        self._clock_lost = 0.0  # seconds reply_clock stood still so far

    def start(self) -> SimBusServer:
        if self._thread is not None:
            return self
        self._master, self._slave, self.device = open_pty()
        self._stop_r, self._stop_w = os.pipe()
        self._loop = _Loop(self.bus, self._master, self.true_timing, False, self.latency_s)
        self._thread = threading.Thread(
            target=self._loop.run, args=(self._stop_r,), name=f"sim-bus {self.device}", daemon=True
        )
        self._thread.start()
        REPLY_CLOCKS[self.device] = self.reply_clock
        return self

    def reply_clock(self) -> float:
        """Seconds for the SDK's reply timeouts (DynamixelBus(reply_clock=...)): wall time
        that stands still while this simulator owes something (unread request bytes, or a
        reply already due). A timeout then means the simulated servo stayed silent, never
        that the machine was too busy to run its thread: tests on a loaded machine see the
        same replies as on an idle one."""
        now = time.perf_counter()
        loop = self._loop
        with self._clock_lock:
            if loop is not None and loop.owes(now):
                self._clock_frozen_at = self._clock_frozen_at or now
                return self._clock_frozen_at - self._clock_lost
            if self._clock_frozen_at:
                self._clock_lost += now - self._clock_frozen_at
                self._clock_frozen_at = 0.0
            return now - self._clock_lost

    @property
    def clock(self):
        """The bus's clock (a VirtualClock where the bus was made with one)."""
        return self.bus.clock

    def port_handler(self, latency_ms: float = 16.0):
        """A dynamixel-sdk PortHandler for this server's device. On a virtual clock it drives
        the clock (see twin.hardware.sim.port); ``latency_ms`` sets its reply timeouts as the
        SDK's LATENCY_TIMER does."""
        from twin.hardware.sim.port import SimPortHandler

        if self._loop is None:
            raise HardwareError("start the simulated bus server before opening a port on it")
        return SimPortHandler(self.device, latency_ms, self._loop)

    def port_factory(self, port_name: str, latency_ms: float):
        """For DynamixelBus(port_factory=...): its port handler on this server."""
        if port_name != self.device:
            raise HardwareError(f"this simulated bus serves {self.device}, not {port_name}")
        return self.port_handler(latency_ms)

    @property
    def stats(self) -> dict[str, int]:
        loop = self._loop
        if loop is None:
            return {}
        return {
            "bytes_in": loop.bytes_in,
            "bytes_out": loop.bytes_out,
            "garbage": loop.parser.garbage,
            "crc_errors": loop.parser.crc_errors,
            **self.bus.counts,
        }

    def close(self) -> None:
        if self._thread is None:
            return
        REPLY_CLOCKS.pop(self.device, None)
        os.write(self._stop_w, b"x")
        self._thread.join(timeout=5)
        self._thread = None
        if self._loop is not None:
            self._loop.close()
        for fd in (self._master, self._slave, self._stop_r, self._stop_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = self._stop_r = self._stop_w = -1

    def __enter__(self) -> SimBusServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


def serve_forever(
    bus: SimBus,
    *,
    true_timing: bool = True,
    on_ready: Callable[[str], None] | None = None,
    duration_s: float | None = None,
    latency_s: float = 0.0,
) -> None:
    """Serve ``bus`` on a new pty in this thread (busy-waiting for exact reply times) until
    Ctrl-C or ``duration_s``; ``on_ready(device)`` is called once the device exists."""
    master, slave, device = open_pty()
    stop_r, stop_w = os.pipe()
    try:
        loop = _Loop(bus, master, true_timing, true_timing, latency_s)
        if on_ready is not None:
            on_ready(device)
        until = None if duration_s is None else time.perf_counter() + duration_s
        loop.run(stop_r, until=until)
        loop.close()
    finally:
        for fd in (master, slave, stop_r, stop_w):
            os.close(fd)


# ---------------------------------------------------------------------- separate process


def child_main(
    control_fd: int,
    bus_kwargs: dict,
    true_timing: bool,
    latency_s: float = 0.0,
    realtime: bool = False,
) -> None:
    """Entry of the SimBusProcess child: serve a bus, take SimBus calls on ``control_fd``.
    With realtime it asks for real-time priority above the arm host's where the OS permits
    (a servo chain does not wait for a CPU), and reports what it got.

    Ctrl-C, SIGTERM and SIGHUP are ignored (a closed terminal hangs up the whole process
    group): the parent decides when the bus goes away, after its on_exit or emergency stop
    has reached the servos; the child also ends when the parent's end of the pipe closes."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)
    scheduling = check_realtime("auto" if realtime else "off", SIM_PRIORITY)
    if scheduling.realtime:
        set_thread_priority(SIM_PRIORITY)  # (the serving loop is this thread)
    conn = Connection(control_fd)
    bus = make_bus(**bus_kwargs)
    master, slave, device = open_pty()
    loop = _Loop(bus, master, true_timing, true_timing, latency_s)

    def send(message) -> bool:
        """False once the parent is gone (it may give up on a slow start and close)."""
        try:
            conn.send(message)
            return True
        except OSError:  # BrokenPipeError, ConnectionResetError
            return False

    if not send(("ready", device, scheduling)):
        for fd in (master, slave):
            os.close(fd)
        return
    stop_r, stop_w = os.pipe()

    def on_control() -> bool:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return False  # the parent is gone
        if msg is None:
            send(("ok", None))
            return False
        method, args, kwargs = msg
        try:
            if method == "stats":
                result = {"bytes_in": loop.bytes_in, "bytes_out": loop.bytes_out, **bus.counts}
            else:
                result = getattr(bus, method)(*args, **kwargs)
        except Exception as exc:  # report to the parent instead of dying
            return send(("error", f"{type(exc).__name__}: {exc}"))
        return send(("ok", result))

    try:
        loop.run(stop_r, {control_fd: on_control})
    finally:
        for fd in (master, slave, stop_r, stop_w):
            os.close(fd)
        conn.close()


class _BusProxy:
    """Calls SimBus methods in the child process: ``proc.bus.move_by_hand(11, 100)``."""

    def __init__(self, proc: SimBusProcess):
        self._proc = proc

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        return lambda *args, **kwargs: self._proc.call(name, *args, **kwargs)


class SimBusProcess:
    """A simulated bus served on a pty by a separate process (``python -m twin.hardware.sim``).

    ``ids``/``model``/``baudrate``/``seed`` and ``servo_kwargs`` (position, return_delay,
    reboot_time_s) build the bus as :func:`make_bus` does. ``bus`` is a proxy whose method
    calls run on the child's SimBus and return their (picklable) results. With
    ``realtime`` the child asks for real-time priority (above the arm host's) where the OS
    permits; ``scheduling`` says what it got.
    """

    def __init__(
        self,
        ids: Iterable[int] = DEFAULT_IDS,
        model: str | int = DEFAULT_MODEL,
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        true_timing: bool = True,
        seed: int = 0,
        models: dict[int, str] | None = None,
        start_timeout_s: float = 30.0,
        latency_s: float = 0.0,
        realtime: bool = False,
        **servo_kwargs,
    ):
        self._kwargs = dict(
            ids=tuple(ids), model=model, baudrate=baudrate, seed=seed, models=models,
            **servo_kwargs,
        )  # fmt: skip
        self.true_timing = true_timing
        self.latency_s = latency_s
        self.realtime = realtime
        self.scheduling: Scheduling | None = None  # what the child got (once started)
        self.start_timeout_s = start_timeout_s
        self.device = ""
        self.bus = _BusProxy(self)
        self._proc: subprocess.Popen | None = None
        self._conn: Connection | None = None
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()

    def start(self) -> SimBusProcess:
        if self._proc is not None:
            return self
        # validate here so a bad model or baud rate fails in the caller, not the child
        make_bus(**self._kwargs)
        ours, theirs = socket.socketpair()
        spec = json.dumps(
            {
                "bus": self._kwargs,
                "true_timing": self.true_timing,
                "latency_s": self.latency_s,
                "realtime": self.realtime,
            }
        )
        cmd = [sys.executable, "-m", "twin.hardware.sim", "--control-fd", str(theirs.fileno())]
        # a session of its own, as the arm host has (twin.hardware.host.host): its own share of
        # the CPU where the kernel groups tasks by session
        self._proc = subprocess.Popen(
            [*cmd, "--spec", spec],
            pass_fds=(theirs.fileno(),),
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        theirs.close()
        self._sock = ours
        self._conn = Connection(os.dup(ours.fileno()))
        if not self._conn.poll(self.start_timeout_s):
            self.close()
            raise HardwareError("simulated bus process did not start")
        try:
            kind, device, self.scheduling = self._conn.recv()
        except EOFError:
            self.close()
            raise HardwareError("simulated bus process exited during start") from None
        self.device = device
        return self

    def call(self, method: str, *args, **kwargs):
        if self._conn is None:
            raise HardwareError("simulated bus process is not running")
        with self._lock:
            self._conn.send((method, args, kwargs))
            kind, result = self._conn.recv()
        if kind == "error":
            raise HardwareError(f"simulated bus: {result}")
        return result

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            if self._conn is not None:
                with self._lock:
                    self._conn.send(None)
                    if self._conn.poll(5):
                        self._conn.recv()
        except (OSError, EOFError, BrokenPipeError):
            pass
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()  # it ignores SIGTERM (see child_main)
            self._proc.wait(timeout=5)
        if self._conn is not None:
            self._conn.close()
        if self._sock is not None:
            self._sock.close()
        self._proc = None
        self._conn = None
        self._sock = None

    def __enter__(self) -> SimBusProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
