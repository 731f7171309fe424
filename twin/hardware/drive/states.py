"""The drive controller's state machine: modes, states, events and the transition table.

Pure: no bus, no threads, no clock. The controller (twin.hardware.drive.controller) does the bus
work of a transition and then fires its event here; what the state becomes is decided by
TRANSITIONS alone, so every path is visible in one table and tested without a port.

States:
  idle            not streaming (mode off)
  running         streaming (drive) or reading (mirror)
  hold            drive, but no fresh pose for watchdog_s: braking to a stop, holding
  fault           consecutive failed cycles; streaming stopped, servos keep their last goal
  hardware_error  a servo raised its alert bit; streaming stopped
  estop           emergency stop: torque off on every servo

Modes and states are string enums, so ``state == "running"`` reads as before.
"""

from __future__ import annotations

from enum import Enum, StrEnum

from twin.errors import HardwareError


class Mode(StrEnum):
    OFF = "off"
    DRIVE = "drive"
    MIRROR = "mirror"


class DriveState(StrEnum):
    IDLE = "idle"
    RUNNING = "running"
    HOLD = "hold"
    FAULT = "fault"
    HARDWARE_ERROR = "hardware_error"
    ESTOP = "estop"

    @property
    def faulted(self) -> bool:
        """Stopped by a fault, a servo's hardware error or an emergency stop: only a
        recovery streams again."""
        return self in _FAULTED

    @property
    def streaming(self) -> bool:
        """Driving or reading the servos: running, or holding after the source went quiet."""
        return self in _STREAMING


class Event(Enum):
    DRIVE_STARTED = "drive started"  # torque on, ramp reset from present positions
    MIRROR_STARTED = "mirror started"  # torque off, first reading stored
    STOPPED = "stopped"  # mode off (on_exit applied or not)
    SOURCE_LOST = "source lost"  # watchdog: no fresh pose for watchdog_s
    SOURCE_FRESH = "source fresh"  # a fresh pose or a playing clip again
    COMM_FAULT = "communication fault"  # max_comm_failures consecutive failed cycles
    HARDWARE_ALERT = "hardware alert"  # a reply with the alert bit
    EMERGENCY_STOP = "emergency stop"  # torque off on every servo
    RECOVERED = "recovered"  # servos answer again (reboot done where needed)


S, E = DriveState, Event
_ANY = tuple(DriveState)
_STREAMING = (S.RUNNING, S.HOLD)
_FAULTED = (S.FAULT, S.HARDWARE_ERROR, S.ESTOP)

# (state, event) -> next state. A pair that is absent leaves the state as it is (an
# event that does not apply there, e.g. a watchdog timeout while idle).
TRANSITIONS: dict[tuple[DriveState, Event], DriveState] = {
    **{(s, E.DRIVE_STARTED): S.RUNNING for s in _ANY},
    **{(s, E.MIRROR_STARTED): S.RUNNING for s in _ANY},
    **{(s, E.STOPPED): S.IDLE for s in (S.IDLE, *_STREAMING)},
    **{(s, E.STOPPED): s for s in _FAULTED},  # mode off; the fault stays to be recovered
    (S.RUNNING, E.SOURCE_LOST): S.HOLD,
    (S.HOLD, E.SOURCE_FRESH): S.RUNNING,
    # a cycle that ends after an emergency stop does not overwrite it: the stop happened
    **{(s, E.COMM_FAULT): S.FAULT for s in _ANY if s is not S.ESTOP},
    **{(s, E.HARDWARE_ALERT): S.HARDWARE_ERROR for s in _ANY if s is not S.ESTOP},
    **{(s, E.EMERGENCY_STOP): S.ESTOP for s in _ANY},
    **{(s, E.RECOVERED): S.IDLE for s in _FAULTED},
}

# the mode an event leaves behind; events not listed keep the mode
MODE_AFTER: dict[Event, Mode] = {
    E.DRIVE_STARTED: Mode.DRIVE,
    E.MIRROR_STARTED: Mode.MIRROR,
    E.STOPPED: Mode.OFF,
    E.EMERGENCY_STOP: Mode.OFF,
    E.RECOVERED: Mode.OFF,
}


def parse_mode(mode: str | Mode) -> Mode:
    try:
        return Mode(mode)
    except ValueError:
        raise HardwareError(
            f"unknown hardware mode {mode!r}; use one of {', '.join(m.value for m in Mode)}"
        ) from None


class DriveStateMachine:
    """mode, state, fault message and the mode a recovery resumes."""

    def __init__(self):
        self.mode = Mode.OFF
        self.state = DriveState.IDLE
        self.fault: str | None = None
        self.resume_mode = Mode.OFF

    def fire(self, event: Event, fault: str | None = None) -> bool:
        """Apply event; True when the table has an entry for it in the current state."""
        nxt = TRANSITIONS.get((self.state, event))
        if nxt is None:
            return False
        if event in (E.COMM_FAULT, E.HARDWARE_ALERT):
            self.resume_mode = self.mode
            self.fault = fault
        elif event is E.EMERGENCY_STOP:
            self.fault = fault
        elif event in (E.DRIVE_STARTED, E.MIRROR_STARTED, E.RECOVERED):
            self.fault = None
        self.state = nxt
        self.mode = MODE_AFTER.get(event, self.mode)
        return True

    @property
    def streaming(self) -> bool:
        """Drive mode sending goals (running or holding)."""
        return self.mode is Mode.DRIVE and self.state.streaming

    @property
    def active(self) -> bool:
        """The bus loop has a cycle to run."""
        return self.streaming or (self.mode is Mode.MIRROR and self.state is S.RUNNING)

    @property
    def faulted(self) -> bool:
        return self.state.faulted
