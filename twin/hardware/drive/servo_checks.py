"""Checks on the servos before the controller turns torque on again: a first goal next to
every servo (entering drive), and servos that come back clean from a reboot (recovery)."""

from __future__ import annotations

import time

import numpy as np

from twin.errors import HardwareError
from twin.hardware.config import ArmConfig
from twin.hardware.drive.safety import GoalLimiter
from twin.hardware.dxl.bus import BusError, ServoHardwareError, hardware_error_words
from twin.hardware.dxl.servo_bus import ServoBus


def check_inside_limits(
    present: np.ndarray, limiter: GoalLimiter, first_dt: float, config: ArmConfig, bus: ServoBus
) -> None:
    """Torque may engage only where the first goal is next to the servo: a servo past its
    limit by more than one step of first_dt would jump to the limit at full speed. Raises
    HardwareError naming each such servo."""
    past = np.maximum(limiter.lo - present, present - limiter.hi)
    far = np.flatnonzero(past > limiter.max_step_ticks(first_dt))
    if not len(far):
        return
    a = config.arrays
    angles = np.degrees(a.ticks_to_angles(present))
    parts = [
        f"{bus.servo(int(a.ids[k]))} is at {angles[k]:.1f}°, outside its limits "
        f"{np.degrees(a.min_rad[k]):g}..{np.degrees(a.max_rad[k]):g}°"
        for k in far
    ]
    raise HardwareError(
        "; ".join(parts) + f" ({config.describe()}). Not driving: move it inside by "
        "hand (`twin mirror` shows the angles), or widen min_deg/max_deg in the config."
    )


def reboot_and_check(bus: ServoBus, ids: list[int], timeout_s: float = 3.0) -> None:
    """Reboot the servos ids, wait until each answers a ping (at most timeout_s), and raise
    ServoHardwareError for one whose hardware error persists."""
    for sid in ids:
        bus.reboot(sid)
    deadline = time.monotonic() + timeout_s
    for sid in ids:
        while True:
            try:
                bus.ping(sid)
                break
            except BusError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
    for sid in ids:
        bits = bus.hardware_error(sid)
        if bits:
            raise ServoHardwareError(
                f"{bus.servo(sid)}: hardware error persists after reboot: "
                f"{hardware_error_words(bits)}",
                sid,
                bits,
            )
