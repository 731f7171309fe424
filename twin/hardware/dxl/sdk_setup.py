"""Set-up of the servos through dynamixel-sdk: ping and scan, one register of one servo read
or written (each reply checked, a lost one tried again), reboot, the Hardware Error Status,
the drive's EEPROM and profile settings, torque on and off, and a sync read of any item.

None of it is the control cycle (twin.hardware.dxl.bus): these are the SDK's own
transactions, one packet at a time, each under the bus lock.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from dynamixel_sdk import (
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
)

from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl.control_table import ITEM, Item
from twin.hardware.dxl.errors import (
    ALERT_BIT,
    comm_reason,
    hardware_error_words,
    status_error_words,
)
from twin.hardware.dxl.link import BusLink
from twin.hardware.dxl.port import IO_ERRORS, BusPort
from twin.hardware.dxl.servo_bus import BusError, ServoHardwareError, ServoInfo

# Profile units (velocity-based profile, Drive Mode bit 2 clear).
PROFILE_VELOCITY_UNIT = ct.RAD_S_PER_VELOCITY_UNIT  # rad/s per unit (0.229 rpm)
PROFILE_ACCELERATION_UNIT = ct.RAD_S2_PER_ACCEL_UNIT  # rad/s² per unit (214.577 rev/min²)

# Connect and set-up: a lost or garbled packet is tried again (a few ms apart, doubling).
CONNECT_TRIES = 6  # at 30 % packet loss, 0.07 % of servos still fail all six
CONNECT_BACKOFF_S = 0.005  # then 10, 20, 40, 50 ms
SETUP_RETRIES = CONNECT_TRIES - 1  # register reads and writes of the set-up


class ServoSetup(BusLink):
    """The servos of one arm on one port, set up through dynamixel-sdk."""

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
            except IO_ERRORS as exc:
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
                except IO_ERRORS as exc:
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
                except IO_ERRORS as exc:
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
                except IO_ERRORS as exc:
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
            except IO_ERRORS as exc:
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
            except IO_ERRORS as exc:
                raise self._io_error(exc) from None
            if result != COMM_SUCCESS:
                reason = comm_reason(result)
                raise BusError(
                    f"{self.servo(sid)}: read hardware error status: {reason}", sid, reason
                )
            return int(value)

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
            except IO_ERRORS:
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

    def sync_read(self, item: Item) -> dict[int, int]:
        """One value of every servo (setup and tests; not the control cycle)."""
        with self.lock:
            port = self._require()
            group = GroupSyncRead(port, self._ph, item.address, item.size)
            for sid in self.ids:
                group.addParam(sid)
            self._group(port, group.txRxPacket, f"sync read of {item.name}")
            return {sid: int(group.getData(sid, item.address, item.size)) for sid in self.ids}

    def _group(self, port: BusPort, transaction, what: str) -> None:
        """One SDK group transaction of the whole bus (call with the lock held); a failure is
        a BusError of the bus (servo_id None) saying what failed."""
        try:
            result = transaction()
        except IO_ERRORS as exc:
            raise self._io_error(exc) from None
        finally:
            port.is_using = False
        if result != COMM_SUCCESS:
            reason = comm_reason(result)
            raise BusError(f"{self.where()}: {what}: {reason}", None, reason)
