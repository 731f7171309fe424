"""The servo bus: DYNAMIXEL Protocol 2.0 over dynamixel-sdk.

One DynamixelBus owns one serial port and the servos of one arm (a list of ids,
in joint order). Per control cycle it sends the goals of every servo in one Sync
Write and reads every present position with one Sync Read, or one Fast Sync Read
where every servo's firmware has it; it never sends one packet per servo in the
cycle. The cycle's packets are built once and written straight to the port, and its
replies are waited for without busy-waiting (the SDK's reads spin); set-up, scans and
single registers go through dynamixel-sdk. Every communication result and every
status error byte is checked: failures raise BusError (naming the servo and the
reason) or come back per servo in a ReadResult, and a servo's alert bit is
turned into its Hardware Error Status in words.

All public methods take the bus lock, so a control thread and an emergency stop
from another thread never interleave packets."""

from __future__ import annotations

import errno
import os
import select
import sys
import termios
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import serial
from dynamixel_sdk import (
    BROADCAST_ID,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p
from twin.hardware.dxl.control_table import ITEM, Item
from twin.hardware.dxl.port_lock import PortLock, make_exclusive
from twin.hardware.dxl.sync_read import FastSyncRead, SyncRead

# Profile units (velocity-based profile, Drive Mode bit 2 clear).
PROFILE_VELOCITY_UNIT = ct.RAD_S_PER_VELOCITY_UNIT  # rad/s per unit (0.229 rpm)
PROFILE_ACCELERATION_UNIT = ct.RAD_S2_PER_ACCEL_UNIT  # rad/s² per unit (214.577 rev/min²)

HARDWARE_ERROR_BITS = {
    0: "input voltage out of range",
    2: "overheating",
    3: "motor encoder failure",
    4: "electrical shock (short circuit or insufficient power)",
    5: "overload (the load exceeds the servo's torque)",
}
STATUS_ERRORS = {
    1: "result fail (the servo could not process the instruction)",
    2: "instruction error (undefined instruction, or action without reg write)",
    3: "CRC error (the servo received a corrupted packet)",
    4: "data range error (value outside the allowed range)",
    5: "data length error (too short for the address)",
    6: "data limit error (value beyond a limit)",
    7: "access error (read-only address, or EEPROM write with torque on)",
}
ALERT_BIT = 0x80
# what a vanished device raises from inside the SDK's reads, writes and buffer flushes
_IO_ERRORS = (serial.SerialException, OSError, termios.error)

COMM_REASONS = {
    COMM_RX_TIMEOUT: "no reply (timeout)",
    COMM_RX_CORRUPT: "corrupt reply (bad CRC or truncated packet)",
    -1000: "port busy",
    -1001: "could not transmit the packet",
    -1002: "no status packet received",
    -2000: "incorrect instruction packet",
    -3000: "still receiving",
    -9000: "not available in this protocol",
}

# Bytes on the wire per cycle for n servos with 4-byte data (8N1: 10 bits a byte):
# sync write 14 + 5n, sync read request 14 + n, then 15 per servo or, for a Fast Sync
# Read, one status packet of 8 + 8n (packet.fast_status_size).
STATUS_REPLY_BYTES = 15  # per servo

READ_MODES = ("sync read", "fast sync read")


# Connect and set-up: a lost or garbled packet is tried again (a few ms apart, doubling).
CONNECT_TRIES = 6  # at 30 % packet loss, 0.07 % of servos still fail all six
CONNECT_BACKOFF_S = 0.005  # then 10, 20, 40, 50 ms
SETUP_RETRIES = CONNECT_TRIES - 1  # register reads and writes of the set-up


def cycle_bytes(n: int, fast: bool = False) -> int:
    """Wire bytes of one sync write + one (fast) sync read of n servos (4-byte data)."""
    replies = p.fast_status_size(n, 4) if fast else STATUS_REPLY_BYTES * n
    return (14 + 5 * n) + (14 + n) + replies


def bus_limit_hz(n: int, baudrate: int, fast: bool = False) -> float:
    """Cycles per second the wire allows: no cycle is shorter than its bytes."""
    return baudrate / (10.0 * cycle_bytes(n, fast))


def hardware_error_words(bits: int) -> str:
    words = [text for bit, text in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERROR_BITS)
    if unknown:
        words.append(f"unknown error bits 0x{unknown:02x}")
    return ", ".join(words) if words else "no error bits set"


def status_error_words(error: int) -> str:
    code = error & ~ALERT_BIT
    parts = []
    if code:
        parts.append(STATUS_ERRORS.get(code, f"unknown status error {code}"))
    if error & ALERT_BIT:
        parts.append("hardware alert")
    return ", ".join(parts)


def comm_reason(result: int) -> str:
    return COMM_REASONS.get(result, f"communication error {result}")


class BusError(HardwareError):
    """A transaction failed. servo_id is None when the whole bus failed."""

    def __init__(self, message: str, servo_id: int | None = None, reason: str = ""):
        super().__init__(message)
        self.servo_id = servo_id
        self.reason = reason or message


class ServoHardwareError(BusError):
    """A servo reports a hardware error (its alert bit; Hardware Error Status in words)."""

    def __init__(self, message: str, servo_id: int, bits: int):
        super().__init__(message, servo_id, hardware_error_words(bits))
        self.bits = bits


@dataclass
class ServoInfo:
    servo_id: int
    model_number: int
    firmware: int

    @property
    def model_name(self) -> str:
        return ct.model_name(self.model_number)


@dataclass
class ReadResult:
    """Present positions of one sync read, in the bus's id order."""

    ticks: np.ndarray  # (J,) int64; the previous value where a servo did not answer
    ok: np.ndarray  # (J,) bool: a valid reply came from this servo
    reasons: dict[int, str] = field(default_factory=dict)  # servo id -> why it failed
    alerts: list[int] = field(default_factory=list)  # ids whose reply had the alert bit
    errors: dict[int, str] = field(default_factory=dict)  # ids with a status error

    @property
    def all_ok(self) -> bool:
        return bool(self.ok.all()) and not self.alerts and not self.errors


class _Port(PortHandler):
    """PortHandler with the adapter's latency timer as a setting (the SDK fixes 16 ms)
    and a monotonic clock for reply timeouts (or the one given: a simulator's, in tests)."""

    def __init__(self, port_name: str, latency_ms: float, clock: Callable[[], float] | None = None):
        super().__init__(port_name)
        self.latency_ms = float(latency_ms)
        self.clock = clock or time.perf_counter

    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK's name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def getCurrentTime(self):  # noqa: N802
        return self.clock() * 1000.0

    def getCFlagBaud(self, baudrate):  # noqa: N802
        # the SDK's list lacks 4.5 Mbps, which the X series and pyserial support
        return baudrate if baudrate in ct.BAUD_RATES else super().getCFlagBaud(baudrate)

    # the control cycle's own I/O: whole packets out, replies in without busy-waiting

    def send(self, packet: bytes) -> None:
        """Write a whole packet to the port now."""
        fd = self.ser.fileno()
        view = memoryview(packet)
        while view:
            try:
                view = view[os.write(fd, view) :]
            except BlockingIOError:
                select.select([], [fd], [], 0.01)  # the adapter's buffer is full

    def reply_deadline(self, reply_bytes: int) -> float:
        """When replies of ``reply_bytes`` on the wire to a request sent just now are late,
        in seconds of this port's clock (the SDK's packet timeout, latency included)."""
        self.setPacketTimeout(reply_bytes)
        return (self.packet_start_time + self.packet_timeout) / 1000.0

    def wait_for_bytes(self, deadline: float) -> bool:
        """Block until bytes wait to be read (True) or this port's clock passes ``deadline``
        (False). A reply clock that stands still while its simulator is behind keeps the
        wait going."""
        fd = self.ser.fileno()
        while True:
            left = deadline - self.clock()
            if select.select([fd], [], [], max(left, 0.0))[0]:
                return True
            if left <= 0.0:
                return False

    def read_waiting(self) -> bytes:
        """The bytes that have arrived (after wait_for_bytes said there are some)."""
        try:
            data = os.read(self.ser.fileno(), 4096)
        except BlockingIOError:
            return b""
        if not data:
            raise serial.SerialException("the port was readable but gave no data (unplugged?)")
        return data


def _has_fast_sync_read(info: ServoInfo) -> bool:
    spec = ct.MODELS_BY_NUMBER.get(info.model_number)
    return spec is not None and spec.has_fast_sync_read(info.firmware)


def _sim_clock(bus: DynamixelBus) -> Callable[[], float] | None:
    """The reply clock of a simulator serving this port in this process (tests), if any."""
    server = sys.modules.get("twin.hardware.sim.server")
    return server.reply_clock_for(bus.port_name) if server is not None else None


class DynamixelBus:
    """One serial port, the servos of one arm (ids in joint order)."""

    def __init__(
        self,
        port: str,
        baudrate: int,
        ids: Sequence[int],
        names: Sequence[str] | None = None,
        latency_ms: float = 16.0,
        protocol: float = 2.0,
        port_factory: Callable[[str, float], PortHandler] | None = None,
        reply_clock: Callable[[], float] | None = None,
    ):
        """``port_factory(port, latency_ms)`` makes the SDK port handler (default: one on the
        wall clock; a simulated bus on a virtual clock gives its own)."""
        if protocol != 2.0:
            raise HardwareError(f"only DYNAMIXEL Protocol 2.0 is supported, not {protocol}")
        if baudrate not in ct.BAUD_RATES:
            raise HardwareError(
                f"{baudrate} is not a DYNAMIXEL baud rate; use one of "
                + ", ".join(str(b) for b in ct.BAUD_RATES)
            )
        self.port_name = str(port)
        self.baudrate = int(baudrate)
        self.ids = [int(i) for i in ids]
        self.names = list(names) if names is not None else [f"id {i}" for i in self.ids]
        self.latency_ms = latency_ms
        self._port_factory = port_factory
        self.reply_clock = reply_clock  # seconds for reply timeouts (default: perf_counter)
        self.lock = threading.RLock()
        self._port: _Port | None = None
        self._owner: PortLock | None = None  # the port's lock file while open
        self._ph = PacketHandler(2.0)
        goal, present = ITEM["Goal Position"], ITEM["Present Position"]
        self._goals = p.SyncWrite(goal.address, goal.size, self.ids)
        self._reads = (
            SyncRead(present.address, present.size, self.ids),
            FastSyncRead(present.address, present.size, self.ids),
        )
        self._read: SyncRead | None = None  # the request whose replies are awaited
        self._deadline = 0.0  # when they are late, in the port's clock
        self.fast_sync_read = False  # every servo answers Fast Sync Read (check_servos)
        self._fast_paused = False  # the last fast read lost a servo: name it with a plain one
        self._last_ticks = np.zeros(len(self.ids), dtype=np.int64)
        self._slot = {sid: k for k, sid in enumerate(self.ids)}

    # naming

    def servo(self, servo_id: int | None) -> str:
        if servo_id is None:
            return f"bus {self.port_name}"
        k = self._slot.get(servo_id)
        return f"servo {servo_id}" + (f" ({self.names[k]})" if k is not None else "")

    def where(self) -> str:
        return f"port {self.port_name} at {self.baudrate} baud"

    # port

    @property
    def is_open(self) -> bool:
        return self._port is not None and self._port.is_open

    def open(self) -> DynamixelBus:
        with self.lock:
            if self.is_open:
                return self
            owner = PortLock(self.port_name).acquire()  # before opening: refuse a 2nd driver
            if self._port_factory is not None:
                port = self._port_factory(self.port_name, self.latency_ms)
            else:
                port = _Port(self.port_name, self.latency_ms, self.reply_clock or _sim_clock(self))
            port.baudrate = self.baudrate
            try:
                ok = port.setBaudRate(self.baudrate)
            except _IO_ERRORS as exc:
                owner.release()
                raise self._open_error(exc) from None
            if not ok:
                owner.release()
                raise HardwareError(f"{self.where()}: the SDK cannot set this baud rate")
            make_exclusive(port.ser.fileno())
            self._owner = owner
            self._port = port
            return self

    def _open_error(self, exc: Exception) -> HardwareError:
        code = None
        cause: BaseException | None = exc
        while cause is not None and code is None:  # pyserial wraps termios errors
            code = getattr(cause, "errno", None)
            if code is None and cause.args and isinstance(cause.args[0], int):
                code = cause.args[0]
            cause = cause.__cause__ or cause.__context__
        if code == errno.ENOENT:
            return HardwareError(
                f"port {self.port_name}: no such device. Is the USB adapter (U2D2) plugged in? "
                "List ports with `ls /dev/ttyUSB* /dev/ttyACM*`, or use --sim for the "
                "simulated bus."
            )
        if code in (errno.EACCES, errno.EPERM):
            return HardwareError(
                f"port {self.port_name}: permission denied. Add yourself to the group that "
                f"owns it (`sudo usermod -aG dialout $USER`, then log in again), or check "
                f"`ls -l {self.port_name}`."
            )
        if code == errno.EBUSY:
            return HardwareError(f"port {self.port_name}: busy; another program has it open")
        if code == errno.ENOTTY:
            return HardwareError(
                f"port {self.port_name}: not a serial device (a plain file?). Name the USB "
                "adapter's device, e.g. /dev/ttyUSB0, or use --sim for the simulated bus."
            )
        if code == errno.EISDIR:
            return HardwareError(f"port {self.port_name}: is a directory, not a serial device")
        return HardwareError(f"port {self.port_name}: cannot open: {exc}")

    def close(self) -> None:
        with self.lock:
            if self._port is not None:
                try:
                    self._port.closePort()
                except Exception:  # closing a vanished device must not mask the real error
                    pass
            self._port = None
            if self._owner is not None:
                self._owner.release()
                self._owner = None

    def release(self) -> None:
        """Forget a transaction cut short by an exception: the SDK's busy flag and any
        replies still arriving (the SDK would refuse every later packet as 'port busy')."""
        with self.lock:
            if self._port is None:
                return
            port = self._port
            port.is_using = False
            self._read = None
            # let replies still on the wire arrive (the SDK's own reply timeout), drop them
            wire_ms = port.tx_time_per_byte * STATUS_REPLY_BYTES * len(self.ids)
            time.sleep(min(wire_ms + 2.0 * self.latency_ms + 2.0, 100.0) / 1000.0)
            try:
                port.clearPort()
            except _IO_ERRORS:
                pass

    def __enter__(self) -> DynamixelBus:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _require(self) -> _Port:
        if self._port is None:
            raise BusError(f"{self.where()}: the port is not open")
        return self._port

    def _io_error(self, exc: Exception) -> BusError:
        if self._port is not None:
            self._port.is_using = False
        return BusError(
            f"{self.where()}: device disconnected or failing ({exc})", None, "device disconnected"
        )

    # single-servo transactions

    def _check(self, sid: int, result: int, error: int, what: str, alert: bool = True) -> None:
        if result != COMM_SUCCESS:
            reason = comm_reason(result)
            raise BusError(f"{self.servo(sid)}: {what}: {reason}", sid, reason)
        if error & ALERT_BIT:
            if alert:
                raise self._alert(sid)
            error &= ~ALERT_BIT
        if error:
            reason = status_error_words(error)
            raise BusError(f"{self.servo(sid)}: {what}: {reason}", sid, reason)

    def _alert(self, sid: int) -> BusError:
        """The error for a servo whose reply had the alert bit: its status in words."""
        try:
            bits = self.hardware_error(sid)
        except ServoHardwareError as exc:
            return exc
        except BusError as exc:
            return BusError(
                f"{self.servo(sid)}: hardware error (its Hardware Error Status could not be "
                f"read: {exc.reason})",
                sid,
                "hardware error",
            )
        return ServoHardwareError(
            f"{self.servo(sid)}: hardware error: {hardware_error_words(bits)}", sid, bits
        )

    def ping(self, sid: int) -> ServoInfo:
        """Model number and firmware of one servo (from its ping reply)."""
        with self.lock:
            port = self._require()
            packet = [0] * 10
            packet[4], packet[5], packet[6], packet[7] = sid, 3, 0, 1  # id, length, PING
            try:
                rx, result, error = self._ph.txRxPacket(port, packet)
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            if result != COMM_SUCCESS:
                reason = comm_reason(result)
                raise BusError(f"{self.servo(sid)}: ping: {reason}", sid, reason)
            if len(rx) != 14:  # e.g. a late reply to an earlier read, taken for this one
                reason = "corrupt reply (not a ping reply)"
                raise BusError(f"{self.servo(sid)}: ping: {reason}", sid, reason)
            info = ServoInfo(sid, rx[9] | (rx[10] << 8), rx[11])
            if error & ~ALERT_BIT:
                reason = status_error_words(error)
                raise BusError(f"{self.servo(sid)}: ping: {reason}", sid, reason)
            return info

    def scan(self, ids: Iterable[int] | None = None) -> list[ServoInfo]:
        """Servos that answer: ids given are pinged one by one; with none, a broadcast
        ping finds every id at once (and its answers are confirmed one by one)."""
        with self.lock:
            port = self._require()
            found: dict[int, ServoInfo] = {}
            if ids is None:
                try:
                    replies, result = self._ph.broadcastPing(port)
                except _IO_ERRORS as exc:
                    raise self._io_error(exc) from None
                candidates = sorted(replies) if result == COMM_SUCCESS else []
                if result not in (COMM_SUCCESS, COMM_RX_TIMEOUT):
                    candidates = list(range(0, 253))  # garbled: ask each id
                ids = sorted(set(candidates) | set(self.ids))
            for sid in ids:
                try:
                    found[sid] = self.ping(sid)
                except BusError as exc:
                    if exc.servo_id is None:
                        raise
            return [found[k] for k in sorted(found)]

    def read(self, sid: int, item: Item, retries: int = SETUP_RETRIES, alert: bool = True) -> int:
        """One register of one servo. A lost or corrupt reply is retried (retries times);
        a status error is not. With alert=False a reply with the alert bit counts as a
        valid reply (the servo processed the instruction) instead of raising."""
        with self.lock:
            port = self._require()
            addr, size = item.address, item.size
            fn = {1: self._ph.read1ByteTxRx, 2: self._ph.read2ByteTxRx, 4: self._ph.read4ByteTxRx}
            for attempt in range(retries + 1):
                try:
                    value, result, error = fn[size](port, sid, addr)
                except _IO_ERRORS as exc:
                    raise self._io_error(exc) from None
                if result == COMM_SUCCESS or attempt == retries:
                    break
            self._check(sid, result, error, f"read {item.name} ({addr})", alert)
            if size == 4 and value >= 1 << 31:
                value -= 1 << 32
            return int(value)

    def write(
        self,
        sid: int,
        item: Item,
        value: int,
        retries: int = SETUP_RETRIES,
        alert: bool = True,
    ) -> None:
        """One register of one servo, confirmed by its status reply (a lost reply is
        retried: writing the same value twice is harmless for these registers). alert as
        for read()."""
        with self.lock:
            port = self._require()
            addr, size = item.address, item.size
            fn = {
                1: self._ph.write1ByteTxRx,
                2: self._ph.write2ByteTxRx,
                4: self._ph.write4ByteTxRx,
            }
            raw = int(value) & ((1 << (8 * size)) - 1)
            for attempt in range(retries + 1):
                try:
                    result, error = fn[size](port, sid, addr, raw)
                except _IO_ERRORS as exc:
                    raise self._io_error(exc) from None
                if result == COMM_SUCCESS or attempt == retries:
                    break
            self._check(sid, result, error, f"write {item.name} ({addr})", alert)

    def reboot(self, sid: int) -> None:
        """Reboot one servo (clears its hardware error; torque is off afterwards)."""
        with self.lock:
            port = self._require()
            try:
                result, error = self._ph.reboot(port, sid)
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            if result != COMM_SUCCESS:
                reason = comm_reason(result)
                raise BusError(f"{self.servo(sid)}: reboot: {reason}", sid, reason)
            if error & ~ALERT_BIT:
                reason = status_error_words(error)
                raise BusError(f"{self.servo(sid)}: reboot: {reason}", sid, reason)

    def hardware_error(self, sid: int) -> int:
        """The Hardware Error Status bits of one servo (0 = none)."""
        with self.lock:
            port = self._require()
            try:
                value, result, _ = self._ph.read1ByteTxRx(
                    port, sid, ITEM["Hardware Error Status"].address
                )
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            if result != COMM_SUCCESS:
                reason = comm_reason(result)
                raise BusError(
                    f"{self.servo(sid)}: read hardware error status: {reason}", sid, reason
                )
            return int(value)

    # whole-arm setup

    def check_servos(self, models: Sequence[int] | None = None) -> list[ServoInfo]:
        """Ping every configured servo, each up to CONNECT_TRIES times with a short back-off
        (a noisy line loses or garbles a packet now and then); a clear error if none or
        some do not answer, telling corrupted replies (noise, baud rate) from silence.

        The control cycle reads with Fast Sync Read from then on if every servo's model and
        firmware (from its ping reply) have it, else with Sync Read: a chain answers a fast
        read together, so one servo without it takes the whole bus back to plain reads."""
        with self.lock:
            self.fast_sync_read = False
            infos, failed = [], {}
            for sid in self.ids:
                info, reasons = self._ping_retrying(sid)
                if info is None:
                    failed[sid] = reasons
                else:
                    infos.append(info)
            if failed:
                raise HardwareError(self._connect_failure(failed))
            if models is not None:
                for info, want in zip(infos, models, strict=True):
                    if info.model_number != want:
                        raise HardwareError(
                            f"{self.servo(info.servo_id)} is a {info.model_name} "
                            f"(model {info.model_number}), the config says "
                            f"{ct.MODEL_NAMES.get(want, want)} (model {want})"
                        )
            self.fast_sync_read = all(_has_fast_sync_read(info) for info in infos)
            self._fast_paused = False
            return infos

    def _ping_retrying(self, sid: int) -> tuple[ServoInfo | None, list[str]]:
        """(its ping reply, or None; the reason of each failed try)."""
        reasons: list[str] = []
        for attempt in range(CONNECT_TRIES):
            try:
                return self.ping(sid), reasons
            except BusError as exc:
                if exc.servo_id is None:
                    raise
                reasons.append(exc.reason)
            if attempt + 1 < CONNECT_TRIES:
                time.sleep(min(CONNECT_BACKOFF_S * 2**attempt, 0.05))
        return None, reasons

    def _connect_failure(self, failed: dict[int, list[str]]) -> str:
        tries = f"{CONNECT_TRIES} tries each"
        corrupt = [s for s, why in failed.items() if any(r.startswith("corrupt") for r in why)]
        if corrupt:
            return (
                f"{self.where()}: "
                + ", ".join(self.servo(s) for s in corrupt)
                + f" answered, but every reply arrived corrupted (bad CRC or truncated; {tries})."
                " That is not a missing servo: look for electrical noise or a loose data "
                "wire, a baud rate the servos only nearly match (--baud), or another program "
                "writing to the port."
            )
        if len(failed) == len(self.ids):
            return (
                f"{self.where()}: no servo answers (expected ids "
                f"{', '.join(map(str, self.ids))}; {tries}). Check the servos' power supply "
                "and cable, the baud rate (--baud) and the ids (`twin scan`)."
            )
        return (
            f"{self.where()}: "
            + ", ".join(self.servo(s) for s in failed)
            + f" did not answer ({tries}); the others did. Check the cable to "
            "that servo and its id (`twin scan`)."
        )

    def configure(
        self,
        operating_mode: int = ct.MODE_POSITION,
        profile_velocity: Sequence[float] | None = None,
        profile_acceleration: Sequence[float] | None = None,
        cancelled: Callable[[], bool] | None = None,
    ) -> None:
        """Return delay 0, operating mode, profiles (rad/s, rad/s²; 0 = off).

        EEPROM values are written only where they differ, turning that servo's torque
        off first (EEPROM is writable only with torque off, as on the real servo). The
        lock is taken servo by servo, and before each servo cancelled() (when given) may
        end it early: an emergency stop from another thread need not wait for all of it."""
        for k, sid in enumerate(self.ids):
            if cancelled is not None and cancelled():
                return
            with self.lock:
                delay = self.read(sid, ITEM["Return Delay Time"])
                mode = self.read(sid, ITEM["Operating Mode"])
                if delay != 0 or mode != operating_mode:
                    if self.read(sid, ITEM["Torque Enable"]):
                        self.write(sid, ITEM["Torque Enable"], 0)
                    if delay != 0:
                        self.write(sid, ITEM["Return Delay Time"], 0)
                    if mode != operating_mode:
                        self.write(sid, ITEM["Operating Mode"], operating_mode)
                if profile_velocity is not None:
                    raw = round(float(profile_velocity[k]) / PROFILE_VELOCITY_UNIT)
                    self.write(sid, ITEM["Profile Velocity"], raw)
                if profile_acceleration is not None:
                    raw = round(float(profile_acceleration[k]) / PROFILE_ACCELERATION_UNIT)
                    self.write(sid, ITEM["Profile Acceleration"], raw)

    def set_torque(self, enabled: bool, ids: Iterable[int] | None = None) -> None:
        """Torque on or off, servo by servo, each write confirmed."""
        with self.lock:
            for sid in self.ids if ids is None else ids:
                self.write(sid, ITEM["Torque Enable"], 1 if enabled else 0)

    def torque_off_all(self) -> list[int]:
        """Emergency stop: torque off on every servo as fast as the bus allows.

        One sync write reaches every servo at once; each servo is then asked, and any
        that still has torque on gets its own write. Returns ids not confirmed off."""
        with self.lock:
            port = self._require()
            # a transaction cut short (Ctrl-C inside the SDK) leaves the port marked busy,
            # and the SDK would refuse every packet of the stop
            port.is_using = False
            torque = ITEM["Torque Enable"]
            group = GroupSyncWrite(port, self._ph, torque.address, torque.size)
            for sid in self.ids:
                group.addParam(sid, [0])
            try:
                group.txPacket()
            except _IO_ERRORS:
                port.is_using = False
            unconfirmed = []
            for sid in self.ids:
                # a servo with a hardware error still answers (alert bit set), and one whose
                # error is not in its Shutdown bits still has torque: it is asked like any
                # other, and only its reply confirms it
                try:
                    if not self.read(sid, ITEM["Torque Enable"], alert=False):
                        continue
                except BusError:
                    pass
                try:
                    self.write(sid, ITEM["Torque Enable"], 0, alert=False)
                except BusError:
                    unconfirmed.append(sid)
            return unconfirmed

    # the control cycle: one packet each way

    @property
    def _fast_next(self) -> bool:
        """Whether the next present-position read is a Fast Sync Read."""
        return bool(self.fast_sync_read and not self._fast_paused)

    @property
    def read_mode(self) -> str:
        """How the next present-position read goes out: "fast sync read" or "sync read"."""
        return READ_MODES[self._fast_next]

    def write_goals(self, ticks: np.ndarray) -> None:
        """Goal positions (J,) int ticks, all servos in one Sync Write."""
        with self.lock:
            port = self._take(self._require(), "sync write of goals")
            try:
                port.send(self._goals.build(ticks))
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            finally:
                port.is_using = False

    def _take(self, port: _Port, what: str) -> _Port:
        """The port for a transaction of the cycle; BusError if one is still under way (the
        SDK's busy flag, which its own transactions keep too)."""
        if port.is_using:
            port.is_using = False
            reason = comm_reason(COMM_PORT_BUSY)
            raise BusError(f"{self.where()}: {what}: {reason}", None, reason)
        port.is_using = True
        return port

    def _group(self, port: _Port, transaction, what: str) -> None:
        """One SDK group transaction of the whole bus (call with the lock held); a failure is
        a BusError of the bus (servo_id None) saying what failed."""
        try:
            result = transaction()
        except _IO_ERRORS as exc:
            raise self._io_error(exc) from None
        finally:
            port.is_using = False
        if result != COMM_SUCCESS:
            reason = comm_reason(result)
            raise BusError(f"{self.where()}: {what}: {reason}", None, reason)

    def request_positions(self) -> None:
        """Send the (Fast) Sync Read request for present positions (replies follow; the port
        stays in use until receive_positions has collected them)."""
        with self.lock:
            fast = self._fast_next
            read, mode = self._reads[fast], READ_MODES[fast]  # built in READ_MODES' order
            port = self._take(self._require(), f"{mode} request")
            try:
                port.clearPort()  # a late reply to an earlier request is not one to this one
                read.begin()
                port.send(read.request)
                self._deadline = port.reply_deadline(read.reply_bytes)
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            self._read = read

    def receive_positions(self) -> ReadResult:
        """Collect the status replies of the request sent by request_positions, waiting for
        them until the port's reply timeout.

        Replies are matched by id, so one lost or corrupt reply does not take the others
        with it; each servo without a valid reply is named with its reason. A fast read
        that lost a servo is followed by a plain one, which names the servo; fast reads
        resume once a plain one finds every servo."""
        with self.lock:
            port = self._require()
            read, self._read = self._read, None
            if read is None:
                port.is_using = False
                raise BusError(f"{self.where()}: no sync read request to collect replies of")
            try:
                done = False
                while not done and port.wait_for_bytes(self._deadline):
                    done = read.feed(port.read_waiting())
            except _IO_ERRORS as exc:
                raise self._io_error(exc) from None
            finally:
                port.is_using = False
            read.end()
            if read.fast or read.all_ok:
                self._fast_paused = not read.all_ok
            res = ReadResult(self._last_ticks.copy(), np.array(read.ok))
            res.alerts = list(read.alerts)
            if read.all_ok:
                res.ticks[:] = np.frombuffer(read.data, dtype="<i4")
                self._last_ticks[:] = res.ticks
                return res
            ok = res.ok
            res.errors = {sid: status_error_words(e) for sid, e in read.errors.items()}
            if ok.any():
                res.ticks[ok] = np.frombuffer(read.data, dtype="<i4")[ok]
                self._last_ticks[:] = res.ticks
            why = comm_reason(COMM_RX_CORRUPT if read.garbled else COMM_RX_TIMEOUT)
            for k in np.flatnonzero(~ok):
                sid = self.ids[k]
                res.reasons[sid] = res.errors.get(sid, why)
            return res

    def read_positions(self) -> ReadResult:
        """Present positions of every servo: one (Fast) Sync Read."""
        with self.lock:
            self.request_positions()
            return self.receive_positions()

    def read_positions_strict(self, retries: int = SETUP_RETRIES) -> np.ndarray:
        """Present positions (set-up: a lost or corrupt reply is tried again), or BusError
        naming the first servo that failed."""
        with self.lock:
            res = self.read_positions()
            for _ in range(retries):
                if res.ok.all() or res.alerts or res.errors:
                    break
                res = self.read_positions()
        if res.alerts:
            raise self._alert(res.alerts[0])
        if not res.ok.all():
            sid, reason = next(iter(res.reasons.items()))
            raise BusError(f"{self.servo(sid)}: read present position: {reason}", sid, reason)
        return res.ticks

    def sync_read(self, item: Item) -> dict[int, int]:
        """One value of every servo (setup and tests; not the control cycle)."""
        with self.lock:
            port = self._require()
            group = GroupSyncRead(port, self._ph, item.address, item.size)
            for sid in self.ids:
                group.addParam(sid)
            self._group(port, group.txRxPacket, f"sync read of {item.name}")
            return {sid: int(group.getData(sid, item.address, item.size)) for sid in self.ids}


__all__ = [
    "BROADCAST_ID",
    "BusError",
    "DynamixelBus",
    "ReadResult",
    "ServoHardwareError",
    "ServoInfo",
    "bus_limit_hz",
    "cycle_bytes",
    "hardware_error_words",
]
