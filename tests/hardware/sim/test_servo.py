"""Simulated servo: control-table rules and motion numbers, on a hand-stepped clock."""

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p
from twin.hardware.sim import SimServo, model_spec
from twin.hardware.sim.profile import plan_position

V_UNIT = 0.229 * 4096 / 60  # ticks/s per Profile Velocity unit
A_UNIT = 214.577 * 4096 / 3600  # ticks/s² per Profile Acceleration unit


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def sim_clock():
    return Clock()


def u32(v, signed=False):
    return int(v).to_bytes(4, "little", signed=signed)


def servo_on(clock, **kw):
    s = SimServo(11, clock=clock, **kw)
    assert s.write(64, b"\x01", clock.t) == 0
    return s


def test_defaults_match_the_emanual():
    s = SimServo(11)
    assert s.get("Model Number") == 1020
    assert s.get("ID") == 11
    assert s.get("Baud Rate") == 3  # created for a 1 Mbps bus
    assert s.get("Return Delay Time") == 250
    assert s.get("Operating Mode") == 3
    assert s.get("Max Position Limit") == 4095 and s.get("Min Position Limit") == 0
    assert s.get("Status Return Level") == 2
    assert s.get("Present Position") == 2048
    assert s.get("Present Input Voltage") == 120
    assert model_spec("xl430-w250").model_number == 1060
    assert model_spec(1200).name == "XL330-M288"
    with pytest.raises(ct.ControlTableError, match="unknown servo model"):
        model_spec("AX-12A")


def test_eeprom_locked_while_torque_on(sim_clock):
    s = SimServo(11, clock=sim_clock)
    assert s.write(11, b"\x04", sim_clock.t) == 0  # extended position, torque off: fine
    s.write(64, b"\x01", sim_clock.t)
    assert s.write(11, b"\x03", sim_clock.t) == p.ERR_ACCESS
    assert s.write(48, u32(3000), sim_clock.t) == p.ERR_ACCESS
    assert s.get("Operating Mode") == 4  # unchanged
    assert s.write(65, b"\x01", sim_clock.t) == 0  # RAM is writable


def test_write_errors(sim_clock):
    s = SimServo(11, clock=sim_clock)
    assert s.write(132, u32(5), sim_clock.t) == p.ERR_ACCESS  # read-only
    assert s.write(116, b"\x00\x08", sim_clock.t) == p.ERR_DATA_LENGTH  # half of a 4-byte item
    assert s.write(118, b"\x00\x00", sim_clock.t) == p.ERR_DATA_LENGTH  # starts inside one
    assert s.write(64, b"\x02", sim_clock.t) == p.ERR_DATA_RANGE
    assert s.write(11, b"\x02", sim_clock.t) == p.ERR_DATA_RANGE  # no mode 2
    assert s.write(14, b"\x00", sim_clock.t) == p.ERR_ACCESS  # reserved address
    s.write(48, u32(3000), sim_clock.t)
    assert s.write(116, u32(3001), sim_clock.t) == p.ERR_DATA_LIMIT
    assert s.write(116, u32(3000), sim_clock.t) == 0
    assert s.write(104, u32(201, True), sim_clock.t) == p.ERR_DATA_LIMIT  # > Velocity Limit
    # several items in one write: Profile Acceleration, Profile Velocity, Goal Position
    assert s.write(108, u32(10) + u32(100) + u32(2500), sim_clock.t) == 0
    assert (s.get("Profile Acceleration"), s.get("Profile Velocity")) == (10, 100)
    assert s.get("Goal Position") == 2500
    err, data = s.read(600, 100, sim_clock.t)
    assert err == p.ERR_ACCESS and data == b""


# the XM430-W350's position loop at its default P gain (800 / 128 PWM units a tick) needs
# 885 PWM units (full duty) for its no-load speed: at speed v it lags v / v0 × 141.6 ticks
V0 = 46.0 * 4096 / 60  # no-load speed at 12 V, ticks/s
KPP = 800 / 128


def lag(v):
    return v / V0 * 885 / KPP


def test_trapezoidal_profile_numbers(sim_clock):
    s = servo_on(sim_clock)
    s.write(108, u32(10), sim_clock.t)
    s.write(112, u32(100), sim_clock.t)
    s.write(116, u32(2048 + 2000), sim_clock.t)
    v, a = 100 * V_UNIT, 10 * A_UNIT  # 1563.3 ticks/s, 2441.4 ticks/s²
    t_acc = v / a
    d_acc = v * v / (2 * a)
    t_total = 2 * t_acc + (2000 - 2 * d_acc) / v
    t0 = sim_clock.t
    sim_clock.t = t0 + 0.3
    # the profile is the trajectory; the horn follows it through the position loop
    assert s.trajectory[0] == pytest.approx(2048 + 0.5 * a * 0.3**2)
    assert s.get("Position Trajectory") == round(2048 + 0.5 * a * 0.3**2)
    assert s.get("Moving") == 1
    sim_clock.t = t0 + 1.0
    x_d = 2048 + d_acc + v * (1.0 - t_acc)
    assert s.trajectory == pytest.approx((x_d, v))
    assert s.get("Velocity Trajectory") == 100
    assert s.get("Present Velocity") == pytest.approx(100, abs=2)  # cruising with it
    assert x_d - s.position == pytest.approx(lag(v), rel=0.1)  # ≈ 70 ticks behind
    assert s.get("Present Current") > 0 and s.get("Present PWM") > 0
    assert s.get("Moving Status") & 0x32 == 0x32  # profile in progress, trapezoidal
    sim_clock.t = t0 + t_total - 0.1
    # (the servo's state is that of its last 1 ms control tick: a fraction of a tick here)
    assert s.trajectory[0] == pytest.approx(2048 + 2000 - 0.5 * a * 0.1**2, abs=0.3)
    sim_clock.t = t0 + t_total + 0.3
    assert s.get("Present Position") == 4048
    assert s.get("Moving") == 0 and s.get("Present Velocity") == 0
    assert s.get("Moving Status") & 0x01  # in position
    assert t_total == pytest.approx(1.9197, abs=1e-3)


def test_triangular_profile_and_unlimited_acceleration(sim_clock):
    s = servo_on(sim_clock)
    s.write(108, u32(10) + u32(100) + u32(2448), sim_clock.t)  # 400 ticks: no cruise
    a = 10 * A_UNIT
    t_half = math.sqrt(400 / a)
    t0 = sim_clock.t
    sim_clock.t = t0 + round(t_half, 3)
    assert s.trajectory[0] == pytest.approx(2048 + 0.5 * a * round(t_half, 3) ** 2)
    sim_clock.t = t0 + 2 * t_half + 0.3
    assert s.get("Present Position") == 2448
    # acceleration 0 = unlimited: the trajectory runs at the profile velocity at once
    s.write(108, u32(0), sim_clock.t)
    s.write(116, u32(2048), sim_clock.t)
    t1 = sim_clock.t
    sim_clock.t = t1 + 0.1
    assert s.trajectory[0] == pytest.approx(2448 - 0.1 * 100 * V_UNIT, abs=V_UNIT * 100e-3)


def test_no_profile_is_a_step_at_the_motors_top_speed(sim_clock):
    s = servo_on(sim_clock)
    s.write(116, u32(4000), sim_clock.t)
    assert s.trajectory[0] == 4000  # Profile Velocity 0: the goal is a step
    sim_clock.t += 0.2
    # full duty: the horn runs at (almost: gear friction) the no-load speed, 46 rpm at 12 V
    assert s.velocity == pytest.approx(V0, rel=0.01)
    assert s.get("Present PWM") == 885
    s.set_input_voltage(10.0)  # the speed follows the supply
    sim_clock.t += 0.1
    assert s.velocity == pytest.approx(V0 * 10 / 12, rel=0.01)


def test_time_based_profile(sim_clock):
    s = SimServo(11, clock=sim_clock)
    s.write(10, b"\x04", sim_clock.t)  # Drive Mode bit 2: time-based profile
    s.write(64, b"\x01", sim_clock.t)
    s.write(108, u32(250) + u32(1000) + u32(3048), sim_clock.t)  # 250 ms accel, 1 s total
    t0 = sim_clock.t
    sim_clock.t = t0 + 0.5
    assert s.trajectory[0] == pytest.approx(2048 + 500)
    sim_clock.t = t0 + 1.0
    assert s.trajectory[0] == pytest.approx(3048)
    sim_clock.t = t0 + 1.3
    assert s.get("Present Position") == 3048


def test_new_goal_while_moving_reverses_smoothly(sim_clock):
    s = servo_on(sim_clock)
    s.write(108, u32(10) + u32(100) + u32(4000), sim_clock.t)
    sim_clock.t += 1.0
    x1, v1 = s.trajectory
    s.write(116, u32(2048), sim_clock.t)  # behind us: brake, then come back
    sim_clock.t += 0.1
    assert s.trajectory[1] == pytest.approx(v1 - 10 * A_UNIT * 0.1)
    assert s.trajectory[0] > x1
    sim_clock.t += 10
    assert s.get("Present Position") == 2048


def test_torque_off_holds_still_and_moves_by_hand(sim_clock):
    s = SimServo(11, clock=sim_clock)
    s.write(116, u32(3000), sim_clock.t)
    sim_clock.t += 1
    assert s.get("Present Position") == 2048  # no torque, no motion
    s.move_by_hand(-300)
    assert s.get("Present Position") == 1748
    s.write(64, b"\x01", sim_clock.t)
    assert s.get("Goal Position") == 1748  # torque on holds where it is
    s.move_by_hand(100)  # pushed with torque on: it returns
    sim_clock.t += 1
    assert s.get("Present Position") == pytest.approx(1748, abs=1)


def test_homing_offset_and_reverse_mode_shift_present_position(sim_clock):
    s = SimServo(11, clock=sim_clock)
    s.write(20, u32(100, True), sim_clock.t)
    assert s.get("Present Position") == 2148
    s.write(10, b"\x01", sim_clock.t)  # reverse
    assert s.get("Present Position") == 2 * 100 - 2148


def test_hardware_error_shuts_torque_off_until_reboot(sim_clock):
    s = servo_on(sim_clock)
    assert s.status_error() == 0
    s.set_hardware_error(ct.HW_OVERLOAD)
    assert s.get("Torque Enable") == 0
    assert s.status_error() == p.ERR_ALERT
    assert s.write(64, b"\x01", sim_clock.t) == p.ERR_ALERT
    assert s.get("Torque Enable") == 0
    s.reboot(sim_clock.t)
    assert s.busy(sim_clock.t) and not s.busy(sim_clock.t + 1)
    assert s.get("Hardware Error Status") == 0
    assert s.write(64, b"\x01", sim_clock.t) == 0
    # input voltage is not a shutdown error by default: alert only
    s.set_input_voltage(8.0)
    assert s.get("Hardware Error Status") == ct.HW_INPUT_VOLTAGE
    assert s.get("Torque Enable") == 1 and s.get("Present Input Voltage") == 80


def test_temperature_rises_with_current_and_trips_overheating(sim_clock):
    s = servo_on(sim_clock)
    t_start = s.temperature
    s.set_load(torque_nm=3.5)  # most of the stall torque (4.1 N·m) against a holding servo
    sim_clock.t += 60
    warm = s.temperature
    assert warm > t_start + 20
    sim_clock.t += 600
    assert s.get("Hardware Error Status") & ct.HW_OVERHEATING
    assert s.get("Torque Enable") == 0
    assert s.get("Present Current") == 0


def test_present_current_follows_motion(sim_clock):
    s = servo_on(sim_clock)
    s.set_load(inertia=0.05)  # a link on the horn, 5 × the motor's reflected inertia
    idle = s.get("Present Current")
    s.write(108, u32(50) + u32(200) + u32(4000), sim_clock.t)
    sim_clock.t += 0.15
    accelerating = s.get("Present Current")
    assert idle == 0  # holding on the goal, no load
    # J·α / Kt: (0.010 + 0.05) kg·m² × 18.7 rad/s² / 1.78 N·m/A = 0.63 A = 234 units of 2.69 mA;
    # the position loop lags the profile, so it takes more while catching up
    assert 0.9 * 234 < accelerating < 1.5 * 234
    assert s.get("Present Velocity") < s.get("Velocity Trajectory")
    sim_clock.t += 5
    assert s.get("Present Current") == 0 and s.get("Present Position") == 4000


def test_reboot_and_factory_reset(sim_clock):
    s = SimServo(11, clock=sim_clock)
    s.write(9, b"\x00", sim_clock.t)
    s.write(65, b"\x01", sim_clock.t)
    s.move_by_hand(5000)
    s.reboot(sim_clock.t)
    assert s.get("LED") == 0 and s.get("Return Delay Time") == 0  # RAM reset, EEPROM kept
    assert s.get("Present Position") == (2048 + 5000) % 4096
    assert s.factory_reset(0x02, sim_clock.t) == 0
    s.apply_factory_reset(0x02, sim_clock.t)
    assert s.get("Return Delay Time") == 250 and s.get("ID") == 11 and s.get("Baud Rate") == 3
    s.apply_factory_reset(0xFF, sim_clock.t)
    assert s.get("ID") == 1 and s.get("Baud Rate") == 1  # 57600: lost to a 1 Mbps bus
    s.write(64, b"\x01", sim_clock.t)
    assert s.factory_reset(0xFF, sim_clock.t) == p.ERR_ACCESS


def test_other_models_differ_where_the_emanual_says():
    xl430 = SimServo(1, "XL430-W250")
    assert xl430.get("Velocity Limit") == 265
    assert xl430.write(102, b"\x00\x00", xl430.clock()) == p.ERR_ACCESS  # no Goal Current
    assert xl430.write(11, b"\x00", xl430.clock()) == p.ERR_DATA_RANGE  # no current mode
    xl330 = SimServo(2, "XL330-M288")
    assert xl330.get("Present Input Voltage") == 50
    assert xl330.get("Current Limit") == 1750
    with pytest.raises(ct.ControlTableError, match="does not support"):
        SimServo(3, "XL330-M288", baudrate=4_500_000)


def test_servo_ids_outside_the_protocol_range_are_refused():
    """Protocol 2.0 ids are 0..252 (253-255 are reserved; 254 is broadcast): a test bus of
    id 300 must not quietly become a servo with id 255."""
    with pytest.raises(ct.ControlTableError, match=r"servo id 300: must be 0\.\.252"):
        SimServo(300)
    with pytest.raises(ct.ControlTableError, match="servo id 254"):
        SimServo(254)


@given(
    st.floats(-5000, 5000),
    st.floats(-4000, 4000),
    st.floats(-5000, 5000),
    st.floats(50, 4000),
    st.one_of(st.just(math.inf), st.floats(100, 50000)),
)
# a hair from the goal, too fast to stop within that distance but inside the tolerance that
# skips the braking step: the first segment must slow down, not speed up
@example(2.6642118325652406e-164, -2.446201733400699e-06, 0.0, 50.0, 100.0)
@settings(max_examples=300, deadline=None)
def test_motion_plan_is_continuous_bounded_and_ends_at_rest_on_goal(x0, v0, goal, vmax, amax):
    if math.isinf(amax):
        v0 = 0.0  # unlimited acceleration: the start velocity does not matter
    segs = plan_position(x0, v0, goal, vmax, amax)
    x, v = x0, v0 if segs else 0.0
    for dur, xs, vs, a in segs:
        assert dur >= 0
        assert xs == pytest.approx(x, abs=1e-6)
        if not math.isinf(amax):  # finite acceleration: no velocity jumps
            assert vs == pytest.approx(v, abs=1e-6)
        assert abs(a) <= amax * (1 + 1e-9) or a == 0
        v_end = vs + a * dur
        # speed never grows beyond the larger of vmax and the starting speed
        assert max(abs(vs), abs(v_end)) <= max(vmax, abs(v0)) * (1 + 1e-9) + 1e-9
        x, v = xs + vs * dur + 0.5 * a * dur * dur, v_end
    assert x == pytest.approx(goal, abs=1e-6)
    if not math.isinf(amax):
        assert v == pytest.approx(0.0, abs=1e-6)
