"""The simulated servo's motor against what its datasheet figures predict (virtual clock).

Prediction of a 90° step, XM430-W350 at 12 V, no load, default gains, from the datasheet
(stall torque 4.1 N·m at 2.3 A, no-load speed 46 rpm, at 12 V) and the e-Manual's position
loop (PWM = Position P Gain / 128 × error in ticks, PWM 885 = full duty):

- the motor's torque–speed line: R = 12 V / 2.3 A, Kt = 4.1 / 2.3 N·m/A, Ke = 12 V / ω0;
  with the rotor's inertia J (0.8 g·cm² × 353.5²) its mechanical time constant is
  τm = J·R / (Kt·Ke) = 11.7 ms;
- beyond 885 / 6.25 = 142 ticks of error the duty is full: θ(t) = ω0 (t − τm (1 − e^(−t/τm)));
- inside, the loop is linear: J ë + (Kt·Ke/R) ė + K e = 0 with K = τ_stall × 6.25/885 per
  tick, ωn = 43 rad/s, ζ = 0.98 (no overshoot).

The simulator runs a discrete 1 kHz controller, integer-free float physics and gear friction,
so it is not the same computation; rise, overshoot and settling must agree within 20 %.
"""

import math

import numpy as np
import pytest

from twin.hardware.dxl import control_table as ct
from twin.hardware.sim import SimServo
from twin.hardware.sim.clock import VirtualClock

TICKS = 4096 / (2 * math.pi)  # ticks a radian


def u32(v, signed=True):
    return int(v).to_bytes(4, "little", signed=signed)


def predicted_step(step_ticks: float, spec=ct.XM430_W350, p_gain: int = 800, dt=1e-5):
    """(rise 10–90 % s, overshoot ticks, settling 2 % s) from the datasheet figures alone."""
    m = spec.motor
    R, Kt = m.nominal_voltage / m.stall_current_a, m.stall_torque_nm / m.stall_current_a
    w0 = m.no_load_rad_s
    Ke = m.nominal_voltage / w0
    J = m.rotor_inertia * m.gear_ratio**2
    b = Kt * Ke / R
    tau = J / b
    kpp = p_gain / 128.0
    sat = 885.0 / kpp  # ticks of error where the duty saturates
    K = m.stall_torque_nm * kpp / 885.0 * TICKS  # N·m per rad in the linear region
    goal = step_ticks / TICKS  # rad
    # phase 1, closed form: when does the error fall to `sat`?
    t = np.arange(0.0, 2.0, dt)
    theta = w0 * (t - tau * (1 - np.exp(-t / tau)))
    k = int(np.argmax(theta >= goal - sat / TICKS))
    e0, v0 = goal - theta[k], w0 * (1 - math.exp(-t[k] / tau))
    # phase 2, closed form of J ë + b ė + K e = 0 from e(0) = e0, ė(0) = −v0
    r = np.roots([J, b, K])
    tt = t[: len(t) - k]
    if np.isreal(r).all() and abs(r[0] - r[1]) > 1e-9:
        r1, r2 = r.real
        c2 = (-v0 - r1 * e0) / (r2 - r1)
        e = (e0 - c2) * np.exp(r1 * tt) + c2 * np.exp(r2 * tt)
    else:
        a, w = r[0].real, abs(r[0].imag)
        e = np.exp(a * tt) * (e0 * np.cos(w * tt) + (-v0 - a * e0) / w * np.sin(w * tt))
    x = np.concatenate([theta[:k], goal - e]) * TICKS
    return _figures(np.arange(len(x)) * dt, x, step_ticks)


def _figures(t, x, step):
    t10 = t[np.argmax(x >= 0.1 * step)]
    t90 = t[np.argmax(x >= 0.9 * step)]
    outside = np.nonzero(np.abs(x - step) > 0.02 * step)[0]
    settle = t[outside[-1] + 1] if len(outside) else 0.0
    return t90 - t10, max(x.max() - step, 0.0), settle


def simulated_step(step_ticks, model="XM430-W350", **servo):
    clock = VirtualClock()
    s = SimServo(1, model, clock=clock, **servo)
    s.write(64, b"\x01", clock())
    s.write(116, u32(2048 + step_ticks), clock())
    xs = []
    for _ in range(1500):
        clock.advance(0.001)
        xs.append(s.position - 2048)
    return np.arange(1, 1501) * 1e-3, np.array(xs), s


def test_step_of_90_degrees_matches_the_datasheet_prediction():
    rise_p, over_p, settle_p = predicted_step(1024)
    # the figures the docstrings quote
    assert rise_p == pytest.approx(0.26, abs=0.01) and over_p < 0.5
    assert settle_p == pytest.approx(0.36, abs=0.01)
    t, x, s = simulated_step(1024)
    rise, over, settle = _figures(t, x, 1024)
    assert rise == pytest.approx(rise_p, rel=0.2)
    assert settle == pytest.approx(settle_p, rel=0.2)
    assert over <= max(0.2 * over_p, 0.5)  # ζ ≈ 1: within half a tick of none
    assert s.get("Present Position") == 2048 + 1024


def test_a_load_inertia_slows_the_step_and_brings_overshoot():
    t, x, _ = simulated_step(1024, load_inertia=0.1)  # an arm link: 10 × the rotor's
    rise, over, _ = _figures(t, x, 1024)
    free_rise = _figures(*simulated_step(1024)[:2], 1024)[0]
    assert rise > free_rise
    assert over > 5  # ζ falls as 1/√J: the heavier horn overshoots


def test_holding_against_a_load_costs_error_and_current():
    clock = VirtualClock()
    s = SimServo(1, clock=clock)
    s.write(64, b"\x01", clock())
    s.set_load(torque_nm=1.0)
    clock.advance(1.0)
    # P loop: 1 N·m needs 1 / (4.1 × 6.25/885) = 34.5 ticks of error, 0.56 A
    assert 2048 - s.position == pytest.approx(1.0 / (4.1 * 6.25 / 885), rel=0.05)
    assert s.get("Present Current") * 2.69e-3 == pytest.approx(1.0 / (4.1 / 2.3), rel=0.05)
    s.write(82, (1000).to_bytes(2, "little"), clock())  # Position I Gain removes it
    clock.advance(5.0)
    assert s.get("Present Position") == 2048


def test_velocity_pwm_and_current_modes_move():
    clock = VirtualClock()
    v = SimServo(1, clock=clock)
    v.write(11, b"\x01", clock())  # velocity mode
    v.write(64, b"\x01", clock())
    v.write(104, u32(100), clock())  # 22.9 rpm
    clock.advance(2.0)
    assert v.get("Present Velocity") == pytest.approx(100, abs=2)
    x = v.position
    clock.advance(1.0)
    assert v.position - x == pytest.approx(100 * ct.TICKS_PER_S_PER_VELOCITY_UNIT, rel=0.03)

    w = SimServo(2, clock=clock)
    w.write(11, b"\x10", clock())  # PWM mode
    w.write(64, b"\x01", clock())
    w.write(100, (442).to_bytes(2, "little", signed=True), clock())  # 50 % duty
    clock.advance(1.0)
    # no load: half the no-load speed (46 rpm at 12 V), less the gear friction
    assert w.get("Present Velocity") * 0.229 == pytest.approx(46 * 442 / 885, rel=0.02)
    assert w.get("Present PWM") == 442

    c = SimServo(3, clock=clock)
    c.write(11, b"\x00", clock())  # current mode
    c.write(64, b"\x01", clock())
    c.write(102, (100).to_bytes(2, "little", signed=True), clock())  # 269 mA
    clock.advance(0.01)  # (soon the back-EMF of the no-load speed leaves no room for it)
    assert c.get("Present Current") == 100
    assert c.get("Present Velocity") > 0  # the torque accelerates the horn


def test_a_stalled_motor_overloads_as_shutdown_says():
    clock = VirtualClock()
    s = SimServo(1, clock=clock)
    s.write(64, b"\x01", clock())
    s.set_load(torque_nm=6.0)  # beyond the 4.1 N·m stall torque: it cannot hold
    s.write(116, u32(2048 + 500), clock())
    clock.advance(0.5)
    assert s.get("Hardware Error Status") == 0  # not yet: a second at full output
    clock.advance(1.0)
    assert s.get("Hardware Error Status") & ct.HW_OVERLOAD
    assert s.get("Torque Enable") == 0  # Shutdown 52 holds the overload bit
    # with overload left out of Shutdown the servo reports it and keeps its torque
    t = SimServo(2, clock=clock)
    t.write(63, bytes((52 & ~ct.HW_OVERLOAD,)), clock())
    t.write(64, b"\x01", clock())
    t.set_load(torque_nm=6.0)
    clock.advance(2.0)
    assert t.get("Hardware Error Status") & ct.HW_OVERLOAD and t.get("Torque Enable") == 1
