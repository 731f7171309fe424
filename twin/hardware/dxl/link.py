"""One arm's servos behind one serial port: their names for messages, the port opened
(its lock file first: one driver per port) and closed, and the lock every transaction holds.

DynamixelBus builds on it: set-up through dynamixel-sdk (twin.hardware.dxl.sdk_setup) and
the control cycle (twin.hardware.dxl.bus).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Self

from dynamixel_sdk import PacketHandler

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl.port import (
    IO_ERRORS,
    BusPort,
    PortFactory,
    open_error,
    served_port_factory,
)
from twin.hardware.dxl.port_lock import PortLock, make_exclusive
from twin.hardware.dxl.servo_bus import BusError

# Bytes on the wire of one servo's status reply to a (plain) Sync Read of 4-byte data.
STATUS_REPLY_BYTES = 15


class PortNames:
    """A port's and its servos' names in messages ("port /dev/ttyUSB0 at 1000000 baud",
    "servo 11 (base_yaw)"), and the check that the baud rate is a DYNAMIXEL one: what a
    bus words, and what a handle whose bus is in another process words the same way."""

    def __init__(self, port: str, baudrate: int, ids: Sequence[int], names=None):
        if baudrate not in ct.BAUD_RATES:
            raise HardwareError(
                f"{baudrate} is not a DYNAMIXEL baud rate; use one of "
                + ", ".join(str(b) for b in ct.BAUD_RATES)
            )
        self.port_name = str(port)
        self.baudrate = int(baudrate)
        self.ids = [int(i) for i in ids]
        self.names = list(names) if names is not None else [f"id {i}" for i in self.ids]
        self._slot = {sid: k for k, sid in enumerate(self.ids)}

    def servo(self, servo_id: int | None) -> str:
        if servo_id is None:
            return f"bus {self.port_name}"
        k = self._slot.get(servo_id)
        return f"servo {servo_id}" + (f" ({self.names[k]})" if k is not None else "")

    def where(self) -> str:
        return f"port {self.port_name} at {self.baudrate} baud"


class BusLink(PortNames):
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
        if protocol != 2.0:
            raise HardwareError(f"only DYNAMIXEL Protocol 2.0 is supported, not {protocol}")
        super().__init__(port, baudrate, ids, names)
        self.latency_ms = latency_ms
        self._port_factory = port_factory
        self.lock = threading.RLock()
        self._port: BusPort | None = None
        self._owner: PortLock | None = None  # the port's lock file while open
        self._ph = PacketHandler(2.0)

    # port

    @property
    def is_open(self) -> bool:
        return self._port is not None and self._port.is_open

    def open(self) -> Self:
        with self.lock:
            if self.is_open:
                return self
            owner = PortLock(self.port_name).acquire()  # before opening: refuse a 2nd driver
            factory = self._port_factory or served_port_factory(self.port_name) or BusPort
            port = factory(self.port_name, self.latency_ms)
            port.baudrate = self.baudrate
            try:
                ok = port.setBaudRate(self.baudrate)
            except IO_ERRORS as exc:
                owner.release()
                raise open_error(self.port_name, exc) from None
            if not ok:
                owner.release()
                raise HardwareError(f"{self.where()}: the SDK cannot set this baud rate")
            make_exclusive(port.ser.fileno())
            self._owner = owner
            self._port = port
            return self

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
            # let replies still on the wire arrive (the SDK's own reply timeout), drop them
            wire_ms = port.tx_time_per_byte * STATUS_REPLY_BYTES * len(self.ids)
            time.sleep(min(wire_ms + 2.0 * self.latency_ms + 2.0, 100.0) / 1000.0)
            try:
                port.clearPort()
            except IO_ERRORS:
                pass

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _require(self) -> BusPort:
        if self._port is None:
            raise BusError(f"{self.where()}: the port is not open")
        return self._port

    def _io_error(self, exc: Exception) -> BusError:
        if self._port is not None:
            self._port.is_using = False
        return BusError(
            f"{self.where()}: device disconnected or failing ({exc})", None, "device disconnected"
        )
