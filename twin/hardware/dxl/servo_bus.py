"""ServoBus: what the drive controller needs from a servo bus.

DynamixelBus (dynamixel-sdk over a serial port) implements it; so can a bus in memory for
tests of the controller's state machine without a pseudo-terminal, or another servo
family's bus. Failures are BusError (servo_id None when the whole bus failed) and
ServoHardwareError (a servo's alert bit), both from twin.hardware.dxl.bus.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import threading

    from twin.hardware.dxl.bus import ReadResult, ServoInfo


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
