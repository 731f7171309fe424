"""What a simulated servo reports: its state, written into the present-value items.

Realtime Tick, Moving, Moving Status, Present PWM, Current (or Load), Velocity, Position,
Velocity and Position Trajectory, Present Input Voltage and Temperature (addresses 120-146)
are packed in one call, in the control table's units, whenever a read can see them.
"""

from __future__ import annotations

from twin.hardware.dxl import control_table as ct
from twin.hardware.sim.memory import (
    A_MOVING_THRESHOLD,
    A_REALTIME_TICK,
    A_TORQUE_ENABLE,
    PRESENT,
    ControlTableMemory,
    get_int,
)
from twin.hardware.sim.motor import SimMotor
from twin.hardware.sim.profile import Profile

# Moving Status bits 0-1 (bits 4-5, the profile's kind, come from the profile)
IN_POSITION = 0x01
PROFILE_ONGOING = 0x02


def _clamp16(v: int) -> int:
    return -32768 if v < -32768 else 32767 if v > 32767 else v


def _clamp32(v: int) -> int:
    return -(1 << 31) if v < -(1 << 31) else (1 << 31) - 1 if v > (1 << 31) - 1 else v


def write_present(
    memory: ControlTableMemory,
    motor: SimMotor,
    profile: Profile,
    state_t: float,
    now: float,
    input_voltage: float,
) -> None:
    """Pack the present values of a servo whose ``motor`` and ``profile`` stand at
    ``state_t`` (its last control tick); Realtime Tick counts ``now``."""
    t = memory.table
    vunit = ct.TICKS_PER_S_PER_VELOCITY_UNIT
    threshold = get_int(t, A_MOVING_THRESHOLD, 4)
    vel_units = round(motor.v / vunit)
    profiling = state_t < profile.end
    moving = profiling or abs(vel_units) > threshold
    status = 0
    torque = t[A_TORQUE_ENABLE] == 1
    if torque and not moving and abs(profile.goal - motor.x) <= threshold:
        status |= IN_POSITION
    if profiling:
        status |= PROFILE_ONGOING | profile.kind
    traj_x, traj_v, _ = profile.at(state_t, motor.x) if torque else (motor.x, 0.0, 0.0)
    spec = memory.spec
    if spec.has("Present Load"):  # XL430: load in 0.1 % of the stall torque
        current = round(1000.0 * motor.current_a / spec.motor.stall_current_a)
    else:
        current = round(motor.current_a * 1000.0 / spec.current_unit_ma)
    PRESENT.pack_into(
        t,
        A_REALTIME_TICK,
        int(now * 1000) % 32768,
        1 if moving else 0,
        status,
        _clamp16(round(motor.pwm)),
        _clamp16(current),
        _clamp32(vel_units),
        _clamp32(round(motor.x)),
        _clamp32(round(traj_v / vunit)),
        _clamp32(round(traj_x)),
        min(max(round(input_voltage * 10), 0), 0xFFFF),
        min(max(round(motor.temperature), 0), 255),
    )
