"""The X series' controllers (after the e-Manual's block diagrams), one 1 ms tick at a time.

- position modes: PWM = KPP·e + KPI·∫e + KPD·ė + KFF1·v_d + KFF2·a_d, with KPP = P/128,
  KPI = I/65536, KPD = D/16, KFF = FF/4 (e in ticks, time in ms), limited by Goal PWM and
  PWM Limit; current-based position mode turns the same output into a current goal, limited
  by Goal Current;
- velocity mode: PWM = KVP·e_v + KVI·∫e_v (KVP = P/128, KVI = I/65536, e_v in 0.229 rpm);
- PWM mode: Goal PWM; current mode: Goal Current.
"""

from __future__ import annotations

from twin.hardware.dxl import control_table as ct
from twin.hardware.sim.memory import (
    A_FF1,
    A_FF2,
    A_GOAL_CURRENT,
    A_GOAL_PWM,
    A_OPERATING_MODE,
    A_POSITION_D_GAIN,
    A_POSITION_I_GAIN,
    A_POSITION_P_GAIN,
    A_PWM_LIMIT,
    A_VELOCITY_I_GAIN,
    A_VELOCITY_P_GAIN,
    ControlTableMemory,
    get_int,
)
from twin.hardware.sim.motor import PWM_MAX

CONTROL_DT_S = 0.001  # the controllers' tick


class Controllers:
    """The position, velocity, current and PWM loops of one servo, reading their gains and
    goals from its control table ``memory``; ``stall_current_a`` scales a current goal."""

    def __init__(self, memory: ControlTableMemory, stall_current_a: float):
        self.memory = memory
        self.stall_current_a = stall_current_a
        self.i_pos = 0.0  # the position error's integral, tick·ms
        self.i_vel = 0.0  # the velocity error's integral
        self._params: tuple | None = None

    def reset(self) -> None:
        """Forget the integrals (torque on, a reboot)."""
        self.i_pos = self.i_vel = 0.0

    def invalidate(self) -> None:
        """The control table changed: decode the gains again on the next tick."""
        self._params = None

    def _gains(self) -> tuple:
        """The control items a tick reads, decoded once per write (not once per tick)."""
        if self._params is None:
            t = self.memory.table
            spec = self.memory.spec
            unit_a = spec.current_unit_ma / 1000.0
            goal_a = (
                get_int(t, A_GOAL_CURRENT, 2, True) * unit_a if spec.has("Goal Current") else 0.0
            )
            self._params = (
                t[A_OPERATING_MODE],
                min(get_int(t, A_PWM_LIMIT, 2), abs(get_int(t, A_GOAL_PWM, 2, True))),
                get_int(t, A_GOAL_PWM, 2, True),
                goal_a,
                get_int(t, A_VELOCITY_P_GAIN, 2) / 128.0,
                get_int(t, A_VELOCITY_I_GAIN, 2) / 65536.0,
                get_int(t, A_POSITION_P_GAIN, 2) / 128.0,
                get_int(t, A_POSITION_I_GAIN, 2) / 65536.0,
                get_int(t, A_POSITION_D_GAIN, 2) / 16.0,
                get_int(t, A_FF1, 2) / 4.0,
                get_int(t, A_FF2, 2) / 4.0,
            )
        return self._params

    def output(
        self, tx: float, tv: float, ta: float, x: float, v: float
    ) -> tuple[float, float | None]:
        """(PWM in Goal PWM units, current goal in A or None) of one control tick that follows
        the trajectory (tx, tv, ta) from the present position ``x`` and velocity ``v``."""
        mode, limit, goal_pwm, goal_a, kvp, kvi, kpp, kpi, kpd, kff1, kff2 = self._gains()
        if mode == ct.MODE_PWM:
            return max(-limit, min(limit, goal_pwm)), None
        if mode == ct.MODE_CURRENT:
            return 0.0, goal_a
        if mode == ct.MODE_VELOCITY:
            e = (tv - v) / ct.TICKS_PER_S_PER_VELOCITY_UNIT
            if kvi > 0:
                cap = PWM_MAX / kvi
                self.i_vel = max(-cap, min(cap, self.i_vel + e))  # per 1 ms tick
            out = kvp * e + kvi * self.i_vel
            return max(-limit, min(limit, out)), None
        e = tx - x  # ticks
        if kpi > 0:
            cap = PWM_MAX / kpi
            self.i_pos = max(-cap, min(cap, self.i_pos + e))  # tick·ms, per 1 ms tick
        # the derivative is of the measurement (ticks per ms): no kick at a step
        out = kpp * e + kpi * self.i_pos + kpd * (tv - v) / 1000.0
        if kff1 or kff2:
            out += kff1 * tv / 1000.0 + kff2 * ta / 1e6
        if mode == ct.MODE_CURRENT_POSITION:
            amps = out / PWM_MAX * self.stall_current_a
            return 0.0, max(-abs(goal_a), min(abs(goal_a), amps))
        return max(-limit, min(limit, out)), None
