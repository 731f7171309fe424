"""The exit policy: what the servos are left as when drive ends or the process does.

apply_on_exit does the config's on_exit on the bus (torque off, or for hold after drive,
ask each servo that its torque is still on). end_hardware decides, from what ends the
process, between an emergency stop and on_exit, does it on a hardware system, and returns
what was done as data (ExitOutcome): the command line words it (twin.cli).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from twin.exit_guard import is_emergency_stop
from twin.hardware.config import ArmConfig, OnExit
from twin.hardware.dxl.bus import BusError
from twin.hardware.dxl.control_table import ITEM
from twin.hardware.dxl.servo_bus import ServoBus

TORQUE_OFF = "torque off"
HOLDING = "holding the last goal (torque on)"


def apply_on_exit(bus: ServoBus, config: ArmConfig, hold: bool) -> tuple[str, list[int]]:
    """Torque off (servo by servo, then the emergency broadcast for any that failed) or,
    for on_exit = hold after drive (hold), ask each servo that its torque is still on
    (mirror had torque off: it stays off). Returns (what was done, in words: TORQUE_OFF or
    HOLDING; the ids that did not confirm it)."""
    if not (hold and config.on_exit == OnExit.HOLD):
        try:
            bus.set_torque(False)
            return TORQUE_OFF, []
        except BusError:
            try:
                return TORQUE_OFF, bus.torque_off_all()
            except BusError:
                return TORQUE_OFF, list(config.servo_ids)
    unconfirmed = []
    for sid in config.servo_ids:
        try:
            if bus.read(sid, ITEM["Torque Enable"], alert=False) != 1:
                unconfirmed.append(sid)
        except BusError:
            unconfirmed.append(sid)
    return HOLDING, unconfirmed


class ExitSettings(Protocol):
    """What ending an arm reads of its config: its on_exit (an OnExit) and every servo id.
    An ArmConfig has them; so does the stand-in of an arm whose host applies its own."""

    @property
    def on_exit(self) -> str: ...
    @property
    def servo_ids(self) -> list[int]: ...


class EndableArm(Protocol):
    """What end_hardware needs of an arm (every ArmHandle has it)."""

    @property
    def config(self) -> ExitSettings: ...
    @property
    def exit_action(self) -> str: ...

    def stop(self) -> list[int] | None: ...
    def emergency_stop(self) -> list[int] | None: ...
    def servo_name(self, servo_id: int | None) -> str: ...


class ExitKind(Enum):
    EMERGENCY_STOP = "emergency stop"  # torque off on every servo, whatever on_exit says
    ON_EXIT = "on_exit"  # the config's on_exit


@dataclass(frozen=True)
class ExitOutcome:
    """How a hardware system was ended: kind, action (what the servos were told, e.g.
    TORQUE_OFF or HOLDING), servo_ids (every servo of the arm), unconfirmed (the ids that
    did not confirm it; None when the servos were never driven) and servo (names a servo
    id for a message)."""

    kind: ExitKind
    action: str
    servo_ids: tuple[int, ...]
    unconfirmed: list[int] | None
    servo: Callable[[int], str]


def end_hardware(hw: EndableArm, exc: BaseException | None = None) -> ExitOutcome:
    """End an arm (an ArmHandle: HardwareSystem, ArmHostClient, RemoteArm) as the process ends.

    exc is what ends it: Ctrl-C is an emergency stop (torque off, whatever on_exit says,
    even while connecting); anything else (SIGTERM, SIGHUP, an error, the end of the
    command) applies on_exit, where a KeyboardInterrupt with on_exit = torque_off takes the
    emergency stop's faster way to it."""
    emergency = exc is not None and is_emergency_stop(exc)
    if emergency or (isinstance(exc, KeyboardInterrupt) and hw.config.on_exit == OnExit.TORQUE_OFF):
        unconfirmed = hw.emergency_stop()  # the fastest torque off, even with the thread stuck
        hw.stop()
        kind = ExitKind.EMERGENCY_STOP if emergency else ExitKind.ON_EXIT
        action = TORQUE_OFF
    else:
        unconfirmed = hw.stop()
        kind, action = ExitKind.ON_EXIT, hw.exit_action
    # servo_name is the bus's naming (HardwareSystem, ArmHostClient); a remote arm names ids
    return ExitOutcome(kind, action, tuple(hw.config.servo_ids), unconfirmed, hw.servo_name)
