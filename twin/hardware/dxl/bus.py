"""The servo bus: DYNAMIXEL Protocol 2.0 over dynamixel-sdk.

One DynamixelBus owns one serial port and the servos of one arm (a list of ids,
in joint order). Per control cycle it sends the goals of every servo in one Sync
Write and reads every present position with one Sync Read, or one Fast Sync Read
where every servo's firmware has it; it never sends one packet per servo in the
cycle. The cycle's packets are built once and written straight to the port, and its
replies are waited for without busy-waiting (the SDK's reads spin); set-up, scans and
single registers go through dynamixel-sdk (twin.hardware.dxl.sdk_setup). Every
communication result and every status error byte is checked: failures raise BusError
(naming the servo and the reason) or come back per servo in a ReadResult, and a servo's
alert bit is turned into its Hardware Error Status in words.

All public methods take the bus lock, so a control thread and an emergency stop
from another thread never interleave packets."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from dynamixel_sdk import BROADCAST_ID, COMM_PORT_BUSY, COMM_RX_CORRUPT, COMM_RX_TIMEOUT

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p
from twin.hardware.dxl.control_table import ITEM
from twin.hardware.dxl.errors import comm_reason, hardware_error_words, status_error_words
from twin.hardware.dxl.link import STATUS_REPLY_BYTES
from twin.hardware.dxl.port import IO_ERRORS, BusPort, PortFactory
from twin.hardware.dxl.sdk_setup import (
    CONNECT_BACKOFF_S,
    CONNECT_TRIES,
    PROFILE_ACCELERATION_UNIT,
    PROFILE_VELOCITY_UNIT,
    SETUP_RETRIES,
    ServoSetup,
)
from twin.hardware.dxl.servo_bus import BusError, ReadResult, ServoHardwareError, ServoInfo
from twin.hardware.dxl.sync_read import FastSyncRead, SyncRead

READ_MODES = ("sync read", "fast sync read")


# Bytes on the wire per cycle for n servos with 4-byte data (8N1: 10 bits a byte):
# sync write 14 + 5n, sync read request 14 + n, then STATUS_REPLY_BYTES per servo or, for
# a Fast Sync Read, one status packet of 8 + 8n (packet.fast_status_size).
def cycle_bytes(n: int, fast: bool = False) -> int:
    """Wire bytes of one sync write + one (fast) sync read of n servos (4-byte data)."""
    replies = p.fast_status_size(n, 4) if fast else STATUS_REPLY_BYTES * n
    return (14 + 5 * n) + (14 + n) + replies


def bus_limit_hz(n: int, baudrate: int, fast: bool = False) -> float:
    """Cycles per second the wire allows: no cycle is shorter than its bytes."""
    return baudrate / (10.0 * cycle_bytes(n, fast))


def _has_fast_sync_read(info: ServoInfo) -> bool:
    spec = ct.MODELS_BY_NUMBER.get(info.model_number)
    return spec is not None and spec.has_fast_sync_read(info.firmware)


class DynamixelBus(ServoSetup):
    """One serial port, the servos of one arm (ids in joint order)."""

    def __init__(
        self,
        port: str,
        baudrate: int,
        ids: Sequence[int],
        names: Sequence[str] | None = None,
        latency_ms: float = 16.0,
        protocol: float = 2.0,
        port_factory: PortFactory | None = None,
    ):
        """``port_factory(port, latency_ms)`` makes the SDK port handler (default: the one a
        simulator serving this port from this process offers, else one on the wall clock)."""
        super().__init__(port, baudrate, ids, names, latency_ms, protocol, port_factory)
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

    def release(self) -> None:
        """Forget a transaction cut short by an exception: the SDK's busy flag, the sync
        read whose replies were awaited and any replies still arriving."""
        with self.lock:
            self._read = None
            super().release()

    # whole-arm check: which servos answer, and which read the cycle uses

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
            except IO_ERRORS as exc:
                raise self._io_error(exc) from None
            finally:
                port.is_using = False

    def _take(self, port: BusPort, what: str) -> BusPort:
        """The port for a transaction of the cycle; BusError if one is still under way (the
        SDK's busy flag, which its own transactions keep too)."""
        if port.is_using:
            port.is_using = False
            reason = comm_reason(COMM_PORT_BUSY)
            raise BusError(f"{self.where()}: {what}: {reason}", None, reason)
        port.is_using = True
        return port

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
            except IO_ERRORS as exc:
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
            except IO_ERRORS as exc:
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


__all__ = [
    "BROADCAST_ID",
    "CONNECT_BACKOFF_S",
    "CONNECT_TRIES",
    "PROFILE_ACCELERATION_UNIT",
    "PROFILE_VELOCITY_UNIT",
    "READ_MODES",
    "SETUP_RETRIES",
    "STATUS_REPLY_BYTES",
    "BusError",
    "DynamixelBus",
    "ReadResult",
    "ServoHardwareError",
    "ServoInfo",
    "bus_limit_hz",
    "comm_reason",
    "cycle_bytes",
    "hardware_error_words",
    "status_error_words",
]
