"""ServoBus: what the drive controller needs from a servo bus, and the types it speaks in.

DynamixelBus (dynamixel-sdk over a serial port) implements it; so can a bus in memory for
tests of the controller's state machine without a pseudo-terminal, or another servo
family's bus. Failures are BusError (servo_id None when the whole bus failed) and
ServoHardwareError (a servo's alert bit); a ping answers a ServoInfo, a read of every
present position a ReadResult.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl.errors import hardware_error_words

if TYPE_CHECKING:
    import threading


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


@runtime_checkable
class ServoBus(Protocol):
    ids: list[int]  # servo ids in joint order
    lock: threading.RLock  # held around every transaction; an emergency stop takes it too

    # naming, for messages
    def servo(self, servo_id: int | None) -> str: ...
    def where(self) -> str: ...

    # the port
    @property
    def is_open(self) -> bool: ...
    def open(self) -> ServoBus: ...
    def close(self) -> None: ...
    def release(self) -> None:
        """Forget a transaction cut short by an exception (replies still arriving)."""

    # setup and recovery
    def ping(self, sid: int) -> ServoInfo: ...
    def check_servos(self, models: Sequence[int] | None = None) -> list[ServoInfo]: ...
    def configure(
        self,
        operating_mode: int = ...,
        profile_velocity: Sequence[float] | None = None,
        profile_acceleration: Sequence[float] | None = None,
        cancelled: Callable[[], bool] | None = None,
    ) -> None: ...
    def set_torque(self, enabled: bool, ids: Iterable[int] | None = None) -> None: ...
    def torque_off_all(self) -> list[int]:
        """Torque off on every servo as fast as possible; ids not confirmed off."""

    def read(self, sid: int, address, retries: int = 1, alert: bool = True) -> int:
        """One register of one servo (address: a control-table item, (address, size))."""

    def reboot(self, sid: int) -> None: ...
    def hardware_error(self, sid: int) -> int: ...

    # the control cycle
    def write_goals(self, ticks: np.ndarray) -> None: ...
    def request_positions(self) -> None: ...
    def receive_positions(self) -> ReadResult: ...
    def read_positions(self) -> ReadResult: ...
    def read_positions_strict(self) -> np.ndarray: ...
