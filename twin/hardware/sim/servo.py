"""One simulated servo: control-table bytes, access rules, and the motor behind them.

The servo runs the X series' controllers (after the e-Manual's block diagrams) on a 1 kHz
control tick, and a DC motor model behind them:

- a profile (Profile Velocity / Profile Acceleration, velocity- or time-based; 0 = a step)
  makes the desired trajectory (Position Trajectory, Velocity Trajectory);
- position modes: PWM = KPP·e + KPI·∫e + KPD·ė + KFF1·v_d + KFF2·a_d, with KPP = P/128,
  KPI = I/65536, KPD = D/16, KFF = FF/4 (e in ticks, time in ms), limited by Goal PWM and
  PWM Limit; current-based position mode turns the same output into a current goal, limited
  by Goal Current; velocity mode: PWM = KVP·e_v + KVI·∫e_v (KVP = P/128, KVI = I/65536,
  e_v in 0.229 rpm); PWM mode: Goal PWM; current mode: Goal Current;
- the motor, from the datasheet's two points of its torque–speed line (stall torque and
  current, no-load speed, at the nominal voltage; all at the horn, through the gear ratio):
  i = (V·duty − Ke·ω)/R, τ = Kt·i − τ_friction − τ_load, (J_rotor·N² + J_load)·ω̇ = τ, with
  R = V/I_stall, Kt = τ_stall/I_stall, Ke = V/ω_no-load. A little gear friction (0.3 % of
  stall torque) holds the horn still; with torque off no current flows and the gears, turned
  from the horn, resist with 20 % of the stall torque (an arm sags only under a real load).

Prediction for a 90° step of an XM430-W350 at 12 V, no load, default gains (P = 800, so the
PWM saturates beyond 885/6.25 = 142 ticks of error): the horn accelerates with the motor's
mechanical time constant τm = J·R/(Kt·Ke) = 11.7 ms to the no-load speed, 46 rpm (276 °/s),
so the rise from 10 % to 90 % takes ≈ 72°/276 °/s ≈ 0.26 s; the last 12° are the linear
second-order loop, ωn = 43 rad/s, ζ = 0.98: no overshoot, settled (2 %) ≈ 0.36 s after the
step. tests/hardware/test_sim_dynamics.py computes these from the datasheet figures and
checks the simulated servo against them.

Present Current, PWM, Velocity and Temperature follow the motor (temperature: I²R heating
with a first-order lag). A load that stalls the motor at full output for a second sets the
overload bit of Hardware Error Status, and the Shutdown item decides whether torque goes off.

State advances lazily: every access passes the clock's time and the servo steps its control
ticks up to it, so results depend on the clock, not on how often it is polled.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable

from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p

Clock = Callable[[], float]

# Addresses used on the hot path, from the control table (the same on every X-series model).
A = {name: item.address for name, item in ct.ITEM.items()}
A_FIRMWARE = A["Firmware Version"]
A_ID = A["ID"]
A_BAUD = A["Baud Rate"]
A_RETURN_DELAY = A["Return Delay Time"]
A_DRIVE_MODE = A["Drive Mode"]
A_OPERATING_MODE = A["Operating Mode"]
A_HOMING_OFFSET = A["Homing Offset"]
A_MOVING_THRESHOLD = A["Moving Threshold"]
A_TEMPERATURE_LIMIT = A["Temperature Limit"]
A_MAX_VOLTAGE = A["Max Voltage Limit"]
A_MIN_VOLTAGE = A["Min Voltage Limit"]
A_VELOCITY_LIMIT = A["Velocity Limit"]
A_MAX_POSITION = A["Max Position Limit"]
A_MIN_POSITION = A["Min Position Limit"]
A_SHUTDOWN = A["Shutdown"]
A_TORQUE_ENABLE = A["Torque Enable"]
A_STATUS_RETURN_LEVEL = A["Status Return Level"]
A_REGISTERED = A["Registered Instruction"]
A_HW_ERROR = A["Hardware Error Status"]
A_GOAL_PWM = A["Goal PWM"]
A_GOAL_CURRENT = A["Goal Current"]
A_GOAL_VELOCITY = A["Goal Velocity"]
A_PROFILE_ACCELERATION = A["Profile Acceleration"]
A_PROFILE_VELOCITY = A["Profile Velocity"]
A_GOAL_POSITION = A["Goal Position"]
A_REALTIME_TICK = A["Realtime Tick"]
A_MOVING = A["Moving"]
A_MOVING_STATUS = A["Moving Status"]
A_PRESENT_PWM = A["Present PWM"]
A_PRESENT_CURRENT = A["Present Current"]
A_PRESENT_VELOCITY = A["Present Velocity"]
A_PRESENT_POSITION = A["Present Position"]
A_VELOCITY_TRAJECTORY = A["Velocity Trajectory"]
A_POSITION_TRAJECTORY = A["Position Trajectory"]
A_PRESENT_VOLTAGE = A["Present Input Voltage"]
A_PRESENT_TEMPERATURE = A["Present Temperature"]
A_PWM_LIMIT = A["PWM Limit"]
A_CURRENT_LIMIT = A["Current Limit"]

# Realtime Tick .. Present Temperature (120-146), packed in one call on every read.
_PRESENT = struct.Struct("<HBBhhiiiiHB")
assert _PRESENT.size == A_PRESENT_TEMPERATURE + 1 - A_REALTIME_TICK
PRESENT_START, PRESENT_END = A_REALTIME_TICK, A_PRESENT_TEMPERATURE + 1

A_VELOCITY_I_GAIN = A["Velocity I Gain"]
A_VELOCITY_P_GAIN = A["Velocity P Gain"]
A_POSITION_D_GAIN = A["Position D Gain"]
A_POSITION_I_GAIN = A["Position I Gain"]
A_POSITION_P_GAIN = A["Position P Gain"]
A_FF2 = A["Feedforward 2nd Gain"]
A_FF1 = A["Feedforward 1st Gain"]
A_BUS_WATCHDOG = A["Bus Watchdog"]
A_PROTOCOL_TYPE = A["Protocol Type"]
A_STARTUP = A["Startup Configuration"]
A_SECONDARY_ID = A["Secondary ID"]
A_BACKUP_READY = A["Backup Ready"]
BACKUP_KEY = b"CTRL"  # the Control Table Backup instruction's parameter after its option
GOALS = (A_GOAL_PWM, A_GOAL_CURRENT, A_GOAL_VELOCITY, A_GOAL_POSITION)
MULTI_TURN_MODES = (ct.MODE_EXTENDED_POSITION, ct.MODE_VELOCITY, ct.MODE_PWM, ct.MODE_CURRENT,
                    ct.MODE_CURRENT_POSITION)  # fmt: skip

AMBIENT_C = 28.0
THERMAL_TAU_S = 120.0
CONTROL_DT_S = 0.001  # the controllers' tick
PWM_MAX = 885.0  # Goal PWM / PWM Limit unit: 885 = 100 % duty
FRICTION_OF_STALL = 0.003  # gear friction, a fraction of the stall torque
BACKDRIVE_OF_STALL = 0.2  # friction of the gears turned from the horn (torque off)
OVERLOAD_OF_STALL = 0.9  # current (of what the supply drives through a stalled motor) ...
OVERLOAD_S = 1.0  # ... held this long is an overload


def _i(table: bytearray, address: int, size: int, signed: bool = False) -> int:
    return int.from_bytes(table[address : address + size], "little", signed=signed)


def _clamp16(v: int) -> int:
    return -32768 if v < -32768 else 32767 if v > 32767 else v


def _clamp32(v: int) -> int:
    return -(1 << 31) if v < -(1 << 31) else (1 << 31) - 1 if v > (1 << 31) - 1 else v


def _put(table: bytearray, address: int, size: int, value: int, signed: bool = False) -> None:
    lo = -(1 << (8 * size - 1)) if signed else 0
    hi = (1 << (8 * size - 1)) - 1 if signed else (1 << (8 * size)) - 1
    value = min(max(int(value), lo), hi)
    table[address : address + size] = value.to_bytes(size, "little", signed=signed)


# A motion plan is a list of segments (t_start, duration, x_start, v_start, accel) in ticks,
# seconds; after the last one the servo rests at the goal (or keeps v, for velocity mode).


def plan_position(
    x0: float, v0: float, goal: float, vmax: float, amax: float
) -> list[tuple[float, float, float, float]]:
    """Segments (duration, x, v, a) of a time-optimal trapezoidal move from (x0, v0) to rest
    at ``goal`` with speed <= vmax and |accel| <= amax (math.inf = unlimited)."""
    segs: list[tuple[float, float, float, float]] = []
    x, v = float(x0), float(v0)
    for _ in range(4):
        d = goal - x
        if abs(d) < 1e-9 and abs(v) < 1e-9:
            break
        if math.isinf(amax):
            if abs(d) > 1e-9:
                speed = vmax
                segs.append((abs(d) / speed, x, math.copysign(speed, d), 0.0))
            break
        s = 1.0 if d > 0 else -1.0 if d < 0 else (1.0 if v < 0 else -1.0)
        w = v * s  # speed toward the goal
        dist = abs(d)
        if w < 0 or w * w / (2 * amax) > dist + 1e-9:
            # moving away, or cannot stop in time: brake to rest first, then plan again
            t = abs(v) / amax
            a = -math.copysign(amax, v)
            segs.append((t, x, v, a))
            x += v * t + 0.5 * a * t * t
            v = 0.0
            continue
        if w > vmax:
            vp = vmax
            a1 = -amax
        else:
            vp = min(vmax, math.sqrt(amax * dist + w * w / 2))
            # below w only where stopping takes a hair (< 1e-9 tick) more than dist
            a1 = amax if vp >= w else -amax
        t1 = abs(vp - w) / amax
        d1 = (vp * vp - w * w) / (2 * a1) if a1 else 0.0
        t3 = vp / amax
        d3 = vp * vp / (2 * amax)
        d2 = max(dist - d1 - d3, 0.0)
        t2 = d2 / vp if vp > 0 else 0.0
        if t1 > 0:
            segs.append((t1, x, s * w, s * a1))
        if t2 > 0:
            segs.append((t2, x + s * d1, s * vp, 0.0))
        if t3 > 0:
            segs.append((t3, x + s * (d1 + d2), s * vp, -s * amax))
        break
    return segs


class SimServo:
    """A simulated X-series servo on a Protocol 2.0 bus.

    ``position`` is the initial Present Position in ticks. ``baudrate`` sets the Baud Rate
    register so the servo answers on a bus of that speed. ``return_delay`` overrides the
    factory Return Delay Time (250 units = 500 µs). ``clock`` returns seconds.
    """

    def __init__(
        self,
        servo_id: int,
        model: str | int | ct.ModelSpec = "XM430-W350",
        *,
        position: float = 2048,
        baudrate: int = 1_000_000,
        return_delay: int | None = None,
        clock: Clock | None = None,
        reboot_time_s: float = 0.05,
        load_inertia: float = 0.0,
        load_torque_nm: float = 0.0,
    ):
        if not 0 <= servo_id <= 252:
            raise ct.ControlTableError(
                f"servo id {servo_id}: must be 0..252 (253-255 are reserved in Protocol 2.0)"
            )
        self.spec = ct.model_spec(model)
        self._clock = clock or time.perf_counter
        self.reboot_time_s = reboot_time_s
        self.table = self.spec.default_table()
        _put(self.table, A_ID, 1, servo_id)
        _put(self.table, A_BAUD, 1, self.spec.baud_code(baudrate))
        if return_delay is not None:
            _put(self.table, A_RETURN_DELAY, 1, return_delay)
        self.plugged = True
        self.load_inertia = float(load_inertia)  # kg·m² on the horn
        self.load_torque_nm = float(load_torque_nm)  # constant torque against the horn
        self._motor_constants()
        self.input_voltage = self.spec.motor.nominal_voltage
        self._pending: tuple[int, bytes] | None = None
        self._busy_until = 0.0
        now = self.clock()
        self._x = float(position)  # present position, ticks (reported frame)
        self._v = 0.0
        self._plan: list[tuple[float, float, float, float, float]] = []
        self._plan_end = now
        self._plan_goal = self._x
        self._velocity_mode_v: float | None = None
        self._profile_type = 0
        self._t = now
        self._temperature = AMBIENT_C
        self._current_a = 0.0
        self._pwm = 0.0
        self._accel = 0.0
        self._i_pos = 0.0
        self._i_vel = 0.0
        self._overload_s = 0.0
        self._quiet = False
        self._params: tuple | None = None
        # Indirect Data address -> its Indirect Address item's address
        self._indirect = {
            f.address: self.spec.item(f.name.replace("Data", "Address")).address
            for f in self.spec.items
            if f.name.startswith("Indirect Data")
        }
        self._heard = now  # when an instruction last reached it (Bus Watchdog)
        self._backup: bytes | None = None  # RAM saved by a Control Table Backup
        self._reset_ram()
        self._write_present(now)

    @property
    def clock(self) -> Clock:
        return self._clock

    @clock.setter
    def clock(self, clock: Clock) -> None:
        """Switch clocks, shifting every stored time so the motion continues seamlessly."""
        if clock is self._clock:
            return
        delta = clock() - self._clock()
        self._clock = clock
        self._t += delta
        self._plan_end += delta
        self._busy_until += delta
        self._plan = [(t0 + delta, *rest) for t0, *rest in self._plan]

    # ------------------------------------------------------------------ registers
    @property
    def id(self) -> int:
        return self.table[A_ID]

    @property
    def speaks_protocol_2(self) -> bool:
        """Protocol Type 2: it answers Protocol 2.0 packets (1 is Protocol 1.0)."""
        return self.table[A_PROTOCOL_TYPE] == 2

    @property
    def speaks_fast_read(self) -> bool:
        """Its firmware answers Fast Sync Read and Fast Bulk Read (see the control table)."""
        return self.spec.has_fast_sync_read(self.table[A_FIRMWARE])

    def heard(self, now: float) -> None:
        """An instruction reached this servo (the Bus Watchdog's clock restarts)."""
        self._advance(now)
        self._heard = now

    @property
    def secondary_id(self) -> int:
        return self.table[A["Secondary ID"]]

    @property
    def model_number(self) -> int:
        return self.spec.model_number

    @property
    def baudrate(self) -> int:
        return self.spec.baud_rates.get(self.table[A_BAUD], 0)

    @property
    def status_return_level(self) -> int:
        return self.table[A_STATUS_RETURN_LEVEL]

    @property
    def return_delay_s(self) -> float:
        return self.table[A_RETURN_DELAY] * ct.RETURN_DELAY_S_PER_UNIT

    @property
    def torque_enabled(self) -> bool:
        return self.table[A_TORQUE_ENABLE] == 1

    @property
    def hardware_error(self) -> int:
        return self.table[A_HW_ERROR]

    def get(self, name: str) -> int:
        """A control-table value by e-manual name (state brought up to the clock's time)."""
        f = self.spec.item(name)
        self.sync()
        return _i(self.table, f.address, f.size, f.signed)

    def set(self, name: str, value: int) -> None:
        """Store a value directly, bypassing access rules (for test setup)."""
        f = self.spec.item(name)
        self.sync()
        _put(self.table, f.address, f.size, value, f.signed)
        self._after_write(f.address, f.address + f.size, self.clock())

    # ------------------------------------------------------------------ physics
    def _motor_constants(self) -> None:
        m = self.spec.motor
        self._R = m.nominal_voltage / m.stall_current_a  # Ω
        self._Kt = m.stall_torque_nm / m.stall_current_a  # N·m/A at the horn
        self._Ke = m.nominal_voltage / m.no_load_rad_s  # V·s/rad at the horn
        self._J = m.rotor_inertia * m.gear_ratio**2  # kg·m² at the horn
        self._friction = FRICTION_OF_STALL * m.stall_torque_nm
        self._backdrive = BACKDRIVE_OF_STALL * m.stall_torque_nm

    def _profile(self, distance: float) -> tuple[float, float]:
        """(vmax ticks/s, amax ticks/s²) of the trajectory, from the profile registers."""
        t = self.table
        pv = _i(t, A_PROFILE_VELOCITY, 4)
        pa = _i(t, A_PROFILE_ACCELERATION, 4)
        if t[A_DRIVE_MODE] & 0x04:  # time-based profile: pv = total ms, pa = accel ms
            total = pv / 1000.0
            acc_t = min(pa / 1000.0, total / 2)
            if total <= 0:
                return math.inf, math.inf
            v = abs(distance) / max(total - acc_t, 1e-9)
            return v, (v / acc_t if acc_t > 0 else math.inf)
        vmax = pv * ct.TICKS_PER_S_PER_VELOCITY_UNIT if pv > 0 else math.inf
        amax = pa * ct.TICKS_PER_S2_PER_ACCEL_UNIT if pa > 0 else math.inf
        return vmax, amax

    def _trajectory(self, now: float) -> tuple[float, float, float]:
        """(x, v, a) the profile asks for at ``now``."""
        for t0, dur, x0, v0, a in self._plan:
            tau = now - t0
            if tau < dur:
                tau = max(tau, 0.0)
                return x0 + v0 * tau + 0.5 * a * tau * tau, v0 + a * tau, a
        if self._velocity_mode_v is not None:
            return self._x, self._velocity_mode_v, 0.0
        return self._plan_goal, 0.0, 0.0

    def _replan(self, now: float) -> None:
        """A new goal (or mode, or torque): the profile starts from the trajectory's state."""
        self._advance(now)
        self._quiet = False
        self._velocity_mode_v = None
        mode = self.table[A_OPERATING_MODE]
        tx, tv, _ = self._trajectory(now) if self._plan else (self._x, self._v, 0.0)
        if not self.torque_enabled:
            self._plan = []
            self._plan_goal = self._x
            self._plan_end = now
            return
        if mode == ct.MODE_VELOCITY:
            vgoal = _i(self.table, A_GOAL_VELOCITY, 4, True) * ct.TICKS_PER_S_PER_VELOCITY_UNIT
            _, amax = self._profile(0.0)
            v_from = tv if self._plan else self._v
            dv = vgoal - v_from
            if math.isinf(amax) or dv == 0:
                self._plan = [(now, 0.0, self._x, vgoal, 0.0)]
            else:
                dur = abs(dv) / amax
                self._plan = [(now, dur, self._x, v_from, math.copysign(amax, dv))]
            self._velocity_mode_v = vgoal
            self._plan_end = now + self._plan[0][1]
            return
        if mode in (ct.MODE_POSITION, ct.MODE_EXTENDED_POSITION, ct.MODE_CURRENT_POSITION):
            goal = float(_i(self.table, A_GOAL_POSITION, 4, True))
            vmax, amax = self._profile(goal - tx)
            if math.isinf(vmax) and math.isinf(amax):
                segs = []  # no profile: the goal is a step
            else:
                segs = plan_position(tx, tv if not math.isinf(amax) else 0.0, goal, vmax, amax)
            plan = []
            t = now
            for dur, x0, v0, a in segs:
                plan.append((t, dur, x0, v0, a))
                t += dur
            self._plan = plan
            self._plan_goal = goal
            self._plan_end = t
            if math.isinf(amax):
                self._profile_type = 0x10  # rectangular
            elif any(seg[4] == 0 for seg in plan):
                self._profile_type = 0x30  # trapezoidal
            else:
                self._profile_type = 0x20  # triangular
            return
        self._plan = []  # current and PWM modes have no profile
        self._plan_goal = self._x
        self._plan_end = now

    def _advance(self, now: float) -> None:
        """Run the control ticks up to ``now`` (and the Bus Watchdog, where it expires)."""
        wd = self.table[A_BUS_WATCHDOG]
        if 0 < wd <= 127 and self.torque_enabled:
            expiry = self._heard + wd * 0.020
            if expiry <= now:
                self._ticks(expiry)
                self._watchdog_expired(expiry)
        self._ticks(now)

    def _watchdog_expired(self, now: float) -> None:
        """No instruction for Bus Watchdog × 20 ms: stop, report -1, refuse goals."""
        t = self.table
        t[A_BUS_WATCHDOG] = 0xFF
        _put(t, A_GOAL_VELOCITY, 4, 0, True)
        _put(t, A_GOAL_PWM, 2, 0, True)
        if self.spec.has("Goal Current"):
            _put(t, A_GOAL_CURRENT, 2, 0, True)
        _put(t, A_GOAL_POSITION, 4, round(self._x), True)
        self._params = None
        self._plan = []
        self._replan(now)

    def _ticks(self, now: float) -> None:
        steps = math.floor((now - self._t) / CONTROL_DT_S + 1e-6)
        if steps <= 0:
            return
        t0 = self._t
        if self._quiet and now >= self._plan_end:
            self._t += steps * CONTROL_DT_S  # nothing moves: skip the ticks
        else:
            for _ in range(steps):
                self._step()
                if self._quiet and self._t >= self._plan_end:
                    self._t += (steps - 1 - _) * CONTROL_DT_S
                    break
        dt = self._t - t0
        # the current heats the windings (I²R); a first-order lag to the steady temperature
        k = 100.0 / self.spec.motor.stall_current_a**2  # °C per A² at steady state
        steady = AMBIENT_C + k * self._current_a**2
        self._temperature = steady + (self._temperature - steady) * math.exp(-dt / THERMAL_TAU_S)
        self._check_hardware()

    def _gains(self) -> tuple:
        """The control items a tick reads, decoded once per write (not once per tick)."""
        if self._params is None:
            t = self.table
            unit_a = self.spec.current_unit_ma / 1000.0
            goal_a = (
                _i(t, A_GOAL_CURRENT, 2, True) * unit_a if self.spec.has("Goal Current") else 0.0
            )
            self._params = (
                t[A_OPERATING_MODE],
                min(_i(t, A_PWM_LIMIT, 2), abs(_i(t, A_GOAL_PWM, 2, True))),
                _i(t, A_GOAL_PWM, 2, True),
                goal_a,
                _i(t, A_VELOCITY_P_GAIN, 2) / 128.0,
                _i(t, A_VELOCITY_I_GAIN, 2) / 65536.0,
                _i(t, A_POSITION_P_GAIN, 2) / 128.0,
                _i(t, A_POSITION_I_GAIN, 2) / 65536.0,
                _i(t, A_POSITION_D_GAIN, 2) / 16.0,
                _i(t, A_FF1, 2) / 4.0,
                _i(t, A_FF2, 2) / 4.0,
            )
        return self._params

    def _control(self, tx: float, tv: float, ta: float) -> tuple[float, float | None]:
        """(PWM in Goal PWM units, current goal in A or None) of one control tick."""
        mode, limit, goal_pwm, goal_a, kvp, kvi, kpp, kpi, kpd, kff1, kff2 = self._gains()
        if mode == ct.MODE_PWM:
            return max(-limit, min(limit, goal_pwm)), None
        if mode == ct.MODE_CURRENT:
            return 0.0, goal_a
        if mode == ct.MODE_VELOCITY:
            e = (tv - self._v) / ct.TICKS_PER_S_PER_VELOCITY_UNIT
            if kvi > 0:
                cap = PWM_MAX / kvi
                self._i_vel = max(-cap, min(cap, self._i_vel + e))  # per 1 ms tick
            out = kvp * e + kvi * self._i_vel
            return max(-limit, min(limit, out)), None
        e = tx - self._x  # ticks
        if kpi > 0:
            cap = PWM_MAX / kpi
            self._i_pos = max(-cap, min(cap, self._i_pos + e))  # tick·ms, per 1 ms tick
        # the derivative is of the measurement (ticks per ms): no kick at a step
        out = kpp * e + kpi * self._i_pos + kpd * (tv - self._v) / 1000.0
        if kff1 or kff2:
            out += kff1 * tv / 1000.0 + kff2 * ta / 1e6
        if mode == ct.MODE_CURRENT_POSITION:
            amps = out / PWM_MAX * self.spec.motor.stall_current_a
            return 0.0, max(-abs(goal_a), min(abs(goal_a), amps))
        return max(-limit, min(limit, out)), None

    def _step(self) -> None:
        """One control tick: the controller, then the motor over the tick, integrated exactly
        (the torque–speed line is linear; friction changes sign only where the horn stops)."""
        h = CONTROL_DT_S
        t_next = self._t + h
        torque = self.table[A_TORQUE_ENABLE] == 1
        integrals = (self._i_pos, self._i_vel)
        if self._plan or self._velocity_mode_v is not None:
            tx, tv, ta = self._trajectory(t_next)
        else:
            tx, tv, ta = self._plan_goal, 0.0, 0.0
        volts = self.input_voltage
        R, Kt, Ke = self._R, self._Kt, self._Ke
        inertia = self._J + self.load_inertia
        w = self._v * ct.RAD_PER_TICK
        load = self.load_torque_nm
        if not torque:
            pwm, damping, drive, stiction = 0.0, 0.0, -load, self._backdrive
        else:
            pwm, amps_goal = self._control(tx, tv, ta)
            stiction = self._friction
            if amps_goal is None:  # voltage drive: the back-EMF damps the horn
                damping, drive = Kt * Ke / R, Kt * volts * pwm / PWM_MAX / R - load
            else:  # the current loop gets what the supply allows at this speed
                hi, lo = (volts - Ke * w) / R, (-volts - Ke * w) / R
                damping, drive = 0.0, Kt * max(lo, min(hi, amps_goal)) - load
        w_end, dx = self._motion(w, drive, damping, stiction, inertia, h)
        if not torque:
            current = 0.0
        elif damping:
            current = (volts * pwm / PWM_MAX - Ke * w_end) / R
        else:
            current = (drive + load) / Kt
            pwm = (current * R + Ke * w_end) / volts * PWM_MAX if volts > 0 else 0.0
        rad = ct.RAD_PER_TICK
        self._accel = (w_end / rad - self._v) / h
        self._x += dx / rad
        self._v = w_end / rad
        self._t = t_next
        self._current_a = current
        self._pwm = pwm
        # a load beyond what the motor gives: the current stays at the stall current's
        if abs(current) >= OVERLOAD_OF_STALL * volts / R:
            self._overload_s += h
        else:
            self._overload_s = max(0.0, self._overload_s - h)
        if self._overload_s >= OVERLOAD_S and not self.table[A_HW_ERROR] & ct.HW_OVERLOAD:
            self._raise_hardware_error(self.table[A_HW_ERROR] | ct.HW_OVERLOAD)
        self._quiet = (
            w_end == 0.0
            and dx == 0.0
            and t_next >= self._plan_end
            and self._i_pos == integrals[0]
            and self._i_vel == integrals[1]
            and self.table[A_OPERATING_MODE] != ct.MODE_VELOCITY
        )

    @staticmethod
    def _motion(w, drive, damping, stiction, inertia, h) -> tuple[float, float]:
        """(ω at the end, angle turned) over ``h`` s of J·ω̇ = drive − damping·ω ∓ friction."""
        dx = 0.0
        for _ in range(2):  # at most one stop (and start the other way) within a tick
            if w == 0.0 and abs(drive) <= stiction:
                return 0.0, dx  # the gear friction holds it
            s = 1.0 if (w > 0.0 or (w == 0.0 and drive > 0.0)) else -1.0
            f = drive - s * stiction
            if damping > 0.0:
                a = damping / inertia
                w_ss = f / damping
                decay = math.exp(-a * h)
                w_end = w_ss + (w - w_ss) * decay
                if w_end * s >= 0.0 or w_ss * s >= 0.0:
                    return w_end, dx + w_ss * h + (w - w_ss) * (1.0 - decay) / a
                t_stop = -math.log(-w_ss / (w - w_ss)) / a  # friction stops it at t_stop
                dx += w_ss * t_stop + (w - w_ss) * (1.0 - math.exp(-a * t_stop)) / a
            else:
                acc = f / inertia
                w_end = w + acc * h
                if w_end * s >= 0.0 or acc * s >= 0.0:
                    return w_end, dx + (w + w_end) * 0.5 * h
                t_stop = -w / acc
                dx += w * t_stop * 0.5
            h -= t_stop
            w = 0.0
        return 0.0, dx

    def _check_hardware(self) -> None:
        t = self.table
        err = t[A_HW_ERROR]
        if self._temperature >= t[A_TEMPERATURE_LIMIT]:
            err |= ct.HW_OVERHEATING
        volts10 = round(self.input_voltage * 10)
        if not _i(t, A_MIN_VOLTAGE, 2) <= volts10 <= _i(t, A_MAX_VOLTAGE, 2):
            err |= ct.HW_INPUT_VOLTAGE
        if err != t[A_HW_ERROR]:
            self._raise_hardware_error(err)

    def _raise_hardware_error(self, bits: int) -> None:
        t = self.table
        t[A_HW_ERROR] = bits & 0xFF
        if bits & t[A_SHUTDOWN] and self.torque_enabled:
            t[A_TORQUE_ENABLE] = 0
            self._current_a = self._pwm = 0.0
            self._plan = []
            self._plan_goal = self._x
            self._velocity_mode_v = None
            self._quiet = False

    def _write_present(self, now: float) -> None:
        t = self.table
        vunit = ct.TICKS_PER_S_PER_VELOCITY_UNIT
        threshold = _i(t, A_MOVING_THRESHOLD, 4)
        vel_units = round(self._v / vunit)
        profiling = self._t < self._plan_end
        moving = profiling or abs(vel_units) > threshold
        status = 0
        torque = t[A_TORQUE_ENABLE] == 1
        if torque and not moving and abs(self._plan_goal - self._x) <= threshold:
            status |= 0x01  # in position
        if profiling:
            status |= 0x02 | self._profile_type
        traj_x, traj_v, _ = self._trajectory(self._t) if torque else (self._x, 0.0, 0.0)
        if self.spec.has("Present Load"):  # XL430: load in 0.1 % of the stall torque
            current = round(1000.0 * self._current_a / self.spec.motor.stall_current_a)
        else:
            current = round(self._current_a * 1000.0 / self.spec.current_unit_ma)
        _PRESENT.pack_into(
            t,
            A_REALTIME_TICK,
            int(now * 1000) % 32768,
            1 if moving else 0,
            status,
            _clamp16(round(self._pwm)),
            _clamp16(current),
            _clamp32(vel_units),
            _clamp32(round(self._x)),
            _clamp32(round(traj_v / vunit)),
            _clamp32(round(traj_x)),
            min(max(round(self.input_voltage * 10), 0), 0xFFFF),
            min(max(round(self._temperature), 0), 255),
        )

    def sync(self, now: float | None = None) -> None:
        """Bring the state and the present-value registers up to ``now``."""
        now = self.clock() if now is None else now
        self._advance(now)
        self._write_present(now)

    # ------------------------------------------------------------------ by hand
    def move_by_hand(self, ticks: float) -> None:
        """Turn the horn by ``ticks`` from outside (a person moving the arm).

        With torque on the servo resists and moves back to its goal."""
        now = self.clock()
        self._advance(now)
        self._x += ticks
        self._v = 0.0
        self._quiet = False
        if not self.torque_enabled:
            self._plan_goal = self._x
        self._write_present(now)

    def set_position(self, ticks: float) -> None:
        """Place the horn at ``ticks`` (Present Position) instantly."""
        self.move_by_hand(ticks - self.position)

    @property
    def position(self) -> float:
        """Present position in ticks (float, not rounded)."""
        self._advance(self.clock())
        return self._x

    @property
    def velocity(self) -> float:
        """Present velocity in ticks per second."""
        self._advance(self.clock())
        return self._v

    @property
    def temperature(self) -> float:
        self._advance(self.clock())
        return self._temperature

    @property
    def trajectory(self) -> tuple[float, float]:
        """(position ticks, velocity ticks/s) the profile asks for now (unrounded)."""
        self._advance(self.clock())
        x, v, _ = self._trajectory(self._t)
        return x, v

    @property
    def current(self) -> float:
        """Motor current in amperes."""
        self._advance(self.clock())
        return self._current_a

    def set_load(self, torque_nm: float | None = None, inertia: float | None = None) -> None:
        """An outside load on the horn: a constant torque against it (N·m; a weight, or a
        joint pressed against a stop) and/or an inertia (kg·m²)."""
        self._advance(self.clock())
        if torque_nm is not None:
            self.load_torque_nm = float(torque_nm)
        if inertia is not None:
            if inertia < 0:
                raise ValueError(f"load inertia {inertia} kg·m²: must be ≥ 0")
            self.load_inertia = float(inertia)
        self._quiet = False

    def set_hardware_error(self, bits: int) -> None:
        """Set Hardware Error Status bits (ct.HW_*); shutdown bits turn torque off."""
        now = self.clock()
        self._advance(now)
        self._raise_hardware_error(self.table[A_HW_ERROR] | bits)
        self._write_present(now)

    def set_input_voltage(self, volts: float) -> None:
        now = self.clock()
        self._advance(now)
        self.input_voltage = float(volts)
        self._check_hardware()
        self._write_present(now)

    def set_temperature(self, celsius: float) -> None:
        now = self.clock()
        self._advance(now)
        self._temperature = float(celsius)
        self._check_hardware()
        self._write_present(now)

    # ------------------------------------------------------------------ protocol
    def status_error(self, error: int = 0) -> int:
        """Status packet error byte: ``error`` plus the alert bit if a hardware error is set."""
        return error | (p.ERR_ALERT if self.table[A_HW_ERROR] else 0)

    def busy(self, now: float) -> bool:
        """True while rebooting (the servo ignores the bus)."""
        return now < self._busy_until

    def read(self, address: int, length: int, now: float) -> tuple[int, bytes]:
        """(error, data) for a Read of ``length`` bytes at ``address``."""
        if length <= 0 or address < 0 or address + length > self.spec.table_size:
            return p.ERR_ACCESS, b""
        self._advance(now)
        end = address + length
        indirect = [a for a in range(address, end) if a in self._indirect]
        if indirect or (address < PRESENT_END and end > PRESENT_START):
            self._write_present(now)
        data = bytearray(self.table[address:end])
        for a in indirect:
            data[a - address] = self.table[self._target(a)]
        return 0, bytes(data)

    def _target(self, data_address: int) -> int:
        """The address an Indirect Data byte stands for (itself while it points at one)."""
        target = _i(self.table, self._indirect[data_address], 2)
        return data_address if target in self._indirect else target

    def check_write(self, address: int, data: bytes) -> int:
        """Error number a Write of ``data`` at ``address`` would get (0 = accepted)."""
        end = address + len(data)
        if not data or address < 0 or end > self.spec.table_size:
            return p.ERR_ACCESS
        fields = self.spec.by_address
        scratch = bytearray(self.table)
        scratch[address:end] = data
        addr = address
        touched = []
        torque_on = self.torque_enabled
        while addr < end:
            f = fields.get(addr)
            if f is None:
                # inside a field that started before address (partial) or unmapped
                for g in self.spec.items:
                    if g.address < addr < g.address + g.size:
                        return p.ERR_DATA_LENGTH
                return p.ERR_ACCESS
            if addr + f.size > end:
                return p.ERR_DATA_LENGTH
            if not f.writable:
                return p.ERR_ACCESS
            if f.eeprom and torque_on:
                return p.ERR_ACCESS
            value = _i(scratch, f.address, f.size, f.signed)
            if not f.in_range(value):
                return p.ERR_DATA_RANGE
            touched.append((f, value))
            addr += f.size
        mode = scratch[A_OPERATING_MODE]
        for f, value in touched:
            a = f.address
            if a == A_GOAL_POSITION and mode == ct.MODE_POSITION:
                lo = _i(scratch, A_MIN_POSITION, 4)
                hi = _i(scratch, A_MAX_POSITION, 4)
                if not lo <= value <= hi:
                    return p.ERR_DATA_LIMIT
            elif a == A_GOAL_VELOCITY and abs(value) > _i(scratch, A_VELOCITY_LIMIT, 4):
                return p.ERR_DATA_LIMIT
            elif a == A_GOAL_CURRENT and abs(value) > _i(scratch, A_CURRENT_LIMIT, 2):
                return p.ERR_DATA_LIMIT
            elif a == A_GOAL_PWM and abs(value) > _i(scratch, A_PWM_LIMIT, 2):
                return p.ERR_DATA_LIMIT
        return 0

    def write(self, address: int, data: bytes, now: float) -> int:
        """Apply a Write; returns the status error byte (alert bit included)."""
        self._advance(now)
        end = address + len(data)
        if any(a in self._indirect for a in range(address, min(end, self.spec.table_size))):
            return self._write_indirect(address, data, now)
        return self._write_direct(address, data, now)

    def _write_indirect(self, address: int, data: bytes, now: float) -> int:
        """A write through Indirect Data: each byte goes where its Indirect Address points;
        runs of consecutive targets are written together (so a 4-byte goal stays whole)."""
        runs: list[list] = []
        for k, byte in enumerate(data):
            a = address + k
            target = self._target(a) if a in self._indirect else a
            if runs and runs[-1][0] + len(runs[-1][1]) == target:
                runs[-1][1].append(byte)
            else:
                runs.append([target, bytearray((byte,))])
        for target, run in runs:
            err = self._check(target, bytes(run))
            if err:
                return self.status_error(err)
        for target, run in runs:
            self._write_direct(target, bytes(run), now, checked=True)
        return self.status_error()

    def _check(self, address: int, data: bytes) -> int:
        err = self.check_write(address, data)
        end = address + len(data)
        if not err and self.table[A_BUS_WATCHDOG] == 0xFF:
            # an expired Bus Watchdog refuses goals until it is cleared (written 0)
            if any(address < g + 2 and g < end for g in GOALS):
                return p.ERR_DATA_RANGE
        return err

    def _write_direct(self, address: int, data: bytes, now: float, checked: bool = False) -> int:
        err = 0 if checked else self._check(address, data)
        if err:
            return self.status_error(err)
        end = address + len(data)
        t = self.table
        if (
            t[A_DRIVE_MODE] & 0x08
            and not self.torque_enabled
            and any(address < g + 2 and g < end for g in GOALS)
            and not t[A_HW_ERROR] & t[A_SHUTDOWN]
        ):  # Drive Mode bit 3: a goal turns torque on
            self._write_direct(A_TORQUE_ENABLE, b"\x01", now, checked=True)
        end = address + len(data)
        old = bytes(self.table[address:end])
        block_torque = (
            address <= A_TORQUE_ENABLE < end
            and data[A_TORQUE_ENABLE - address] == 1
            and self.table[A_HW_ERROR] & self.table[A_SHUTDOWN]
        )
        self.table[address:end] = data
        if block_torque:  # a shutdown error holds torque off until reboot
            self.table[A_TORQUE_ENABLE] = 0
        self._after_write(address, end, now, old)
        return self.status_error()

    def _after_write(self, start: int, end: int, now: float, old: bytes | None = None) -> None:
        self._quiet = False  # gains, limits, modes: the next tick may move
        self._params = None

        def touched(addr: int, size: int = 1) -> bool:
            return start < addr + size and addr < end

        def old_value(addr: int, size: int, signed: bool = False) -> int:
            if old is None or not (start <= addr and addr + size <= end):
                return _i(self.table, addr, size, signed)
            return int.from_bytes(old[addr - start : addr - start + size], "little", signed=signed)

        if (touched(A_HOMING_OFFSET, 4) or touched(A_OPERATING_MODE)) and old is not None:
            old_mode = old_value(A_OPERATING_MODE, 1)
            mode = self.table[A_OPERATING_MODE]
            delta = self._offset(mode, _i(self.table, A_HOMING_OFFSET, 4, True)) - self._offset(
                old_mode, old_value(A_HOMING_OFFSET, 4, True)
            )
            self._x += delta
            self._plan_goal += delta
            if mode == ct.MODE_POSITION and old_mode in MULTI_TURN_MODES:
                # back to one turn: the turns are forgotten, Present Position is 0..4095
                offset = self._offset(mode, _i(self.table, A_HOMING_OFFSET, 4, True))
                self._x = (self._x - offset) % ct.TICKS_PER_REV + offset
                self._plan_goal = self._x
        if touched(A_DRIVE_MODE) and old is not None:
            if (self.table[A_DRIVE_MODE] ^ old_value(A_DRIVE_MODE, 1)) & 0x01:
                offset = _i(self.table, A_HOMING_OFFSET, 4, True)
                self._x = 2 * offset - self._x
                self._plan_goal = self._x
        if touched(A_TORQUE_ENABLE):
            was_on = old_value(A_TORQUE_ENABLE, 1) == 1
            if self.torque_enabled and not was_on:
                # holding starts at the present position
                _put(self.table, A_GOAL_POSITION, 4, round(self._x), True)
                self._i_pos = self._i_vel = 0.0
                self._replan(now)
            elif not self.torque_enabled:
                self._replan(now)
        if touched(A_GOAL_POSITION, 4) or touched(A_GOAL_VELOCITY, 4) or touched(A_OPERATING_MODE):
            self._replan(now)

    @staticmethod
    def _offset(mode: int, homing_offset: int) -> int:
        """The Homing Offset in effect: position mode ignores one beyond ±1024."""
        if mode == ct.MODE_POSITION and abs(homing_offset) > ct.HOMING_OFFSET_POSITION_MODE:
            return 0
        return homing_offset

    def reg_write(self, address: int, data: bytes, now: float) -> int:
        err = self.check_write(address, data)
        if err:
            return self.status_error(err)
        self._pending = (address, bytes(data))
        self.table[A_REGISTERED] = 1
        return self.status_error()

    def action(self, now: float) -> int:
        if self._pending is None:
            return self.status_error(p.ERR_INSTRUCTION)
        address, data = self._pending
        self._pending = None
        self.table[A_REGISTERED] = 0
        return self.write(address, data, now)

    def _reset_ram(self) -> None:
        defaults = self.spec.default_table()
        self.table[ct.EEPROM_END :] = defaults[ct.EEPROM_END :]
        self._pending = None
        _put(self.table, A_GOAL_POSITION, 4, round(self._x), True)
        self._plan = []
        self._plan_goal = self._x
        self._v = 0.0
        self._velocity_mode_v = None
        self._i_pos = self._i_vel = 0.0
        self._quiet = False
        self._params = None
        self.table[A_BACKUP_READY] = 1 if self._backup is not None else 0

    def backup(self, params: bytes, now: float) -> int:
        """Control Table Backup: option 1 stores the RAM settings, 2 restores them."""
        if len(params) != 5 or params[1:] != BACKUP_KEY or params[0] not in (1, 2):
            return self.status_error(p.ERR_DATA_RANGE)
        if self.torque_enabled:
            return self.status_error(p.ERR_ACCESS)
        if params[0] == 1:
            self._backup = bytes(self.table[ct.EEPROM_END :])
            self.table[A_BACKUP_READY] = 1
            return self.status_error()
        if self._backup is None:
            return self.status_error(p.ERR_RESULT_FAIL)
        self._restore(now)
        return self.status_error()

    def _restore(self, now: float) -> None:
        """The backed-up values of the writable RAM items (not torque, not the goals)."""
        for f in self.spec.items:
            if f.eeprom or not f.writable or f.address in (A_TORQUE_ENABLE, *GOALS):
                continue
            start = f.address - ct.EEPROM_END
            self.table[f.address : f.end] = self._backup[start : start + f.size]
        self._after_write(ct.EEPROM_END, self.spec.table_size, now)

    def reboot(self, now: float) -> None:
        """Restart: RAM back to defaults, hardware errors cleared, torque off; busy a while."""
        self._advance(now)
        if self.table[A_OPERATING_MODE] == ct.MODE_POSITION:
            offset = self._offset(ct.MODE_POSITION, _i(self.table, A_HOMING_OFFSET, 4, True))
            self._x = (self._x - offset) % ct.TICKS_PER_REV + offset
        self._reset_ram()
        self._busy_until = now + self.reboot_time_s
        self._heard = now
        startup = self.table[A_STARTUP] if self.spec.has("Startup Configuration") else 0
        if startup & 0x02 and self._backup is not None:
            self._restore(now)  # Startup Configuration bit 1: RAM restored from the backup
        if startup & 0x01:
            self.table[A_TORQUE_ENABLE] = 1  # Startup Configuration bit 0: torque on at boot
            self._after_write(A_TORQUE_ENABLE, A_TORQUE_ENABLE + 1, now, b"\x00")
        self._write_present(now)

    def factory_reset(self, option: int, now: float) -> int:
        """Reset the control table (0xFF all, 0x01 all but ID, 0x02 all but ID and baud)."""
        if option not in (0xFF, 0x01, 0x02):
            return self.status_error(p.ERR_DATA_RANGE)
        if self.torque_enabled:
            return self.status_error(p.ERR_ACCESS)
        return self.status_error()

    def apply_factory_reset(self, option: int, now: float) -> None:
        """Second half of a factory reset, after the status packet went out."""
        keep_id = self.table[A_ID]
        keep_baud = self.table[A_BAUD]
        self.table[: ct.EEPROM_END] = self.spec.default_table()[: ct.EEPROM_END]
        if option in (0x01, 0x02):
            self.table[A_ID] = keep_id
        if option == 0x02:
            self.table[A_BAUD] = keep_baud
        self.reboot(now)

    def power_cycle(self) -> None:
        """Power off and on: EEPROM kept, RAM reset."""
        self.reboot(self.clock())
