"""Joint-map configs: the default file, validation messages, calibration saves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.hardware.kit import default_toml, omx_skeleton
from twin.errors import ConfigError
from twin.hardware.config import limits_that_fit, load_config, parse_config, save_zero_offsets
from twin.hardware.drive.joint_map import JointMap

J0, J1 = "joints[0] (base_yaw)", "joints[1] (shoulder)"


def test_default_config_is_the_openmanipulator_x():
    c = load_config()
    assert c.name == "OpenMANIPULATOR-X"
    assert c.baudrate == 1_000_000 and c.protocol == 2.0 and c.rate_hz == 100.0
    assert c.joint_names == ["base_yaw", "shoulder", "elbow", "wrist", "gripper"]
    assert c.servo_ids == [11, 12, 13, 14, 15]
    assert {j.model for j in c.joints} == {"XM430-W350"}
    assert all(j.model_number == 1020 for j in c.joints)
    lim = {j.name: (j.min_rad, j.max_rad) for j in c.joints}
    # ROBOTIS's ROS 2 URDF's limits (+π stops at the servo's last tick)
    assert lim["base_yaw"] == pytest.approx((-math.pi, math.pi * 2047 / 2048))
    assert lim["shoulder"] == pytest.approx((-1.5, 1.5))
    assert lim["elbow"] == pytest.approx((-1.5, 1.4))
    assert lim["wrist"] == pytest.approx((-1.7, 1.97))
    g = c.joint("gripper")
    # finger travel -0.011 .. 0.020 m through the ratio (1 rad per 0.015 m)
    assert g.ratio == pytest.approx(1 / 0.015)
    assert g.min_rad / g.ratio == pytest.approx(-0.011)
    assert g.max_rad / g.ratio == pytest.approx(0.020)
    # ticks = 2048 + angle × 4096 / 2π, inside the angle limits: base_yaw the full turn
    a = c.arrays
    assert a.tick_lo[0] == 0 and a.tick_hi[0] == 4095
    assert np.all(a.tick_lo >= 0) and np.all(a.tick_hi <= 4095)


def _mutate(old: str, new: str, count: int = 1) -> str:
    text = default_toml()
    assert old in text, old
    return text.replace(old, new, count)


BAD = [
    # (edit, key named in the message, problem words)
    (("servo_id = 12", "servo_id = 11"), f"{J1}.servo_id", "duplicate servo id 11"),
    (('name = "elbow"', 'name = "shoulder"'), "joints[2] (shoulder).name", "listed twice"),
    (("servo_id = 13", "servo_id = 253"), "servo_id", "must be 0..252"),
    (('model = "XM430-W350"', 'model = "XM999"'), f"{J0}.model", "unknown servo model"),
    (("min_deg = -180.0", "min_deg = -200.0"), f"{J0}.min_deg", "outside the servo's range"),
    (("max_deg = 85.943669 ", "max_deg = -150.0 "), f"{J1}.min_deg", "must be below max_deg"),
    (("zero_offset_ticks = 2048", "zero_offset_ticks = 5000"), "zero_offset_ticks", "range"),
    (("direction = 1", "direction = 2"), f"{J0}.direction", "must be 1 or -1"),
    (("baudrate = 1000000", "baudrate = 123"), "bus.baudrate", "not a DYNAMIXEL baud rate"),
    (("protocol = 2.0", "protocol = 1.0"), "bus.protocol", "only Protocol 2.0"),
    (("servo_id = 14", 'servo_id = "14"'), "joints[3].servo_id", "must be an integer, got '14'"),
    (("servo_id = 14", "servo_idd = 14"), "joints[3].servo_idd", "unknown key"),
    (("max_velocity_deg_s = 180.0", "max_velocity_deg_s = 0.0"), "max_velocity_deg_s", "> 0"),
    (('on_exit = "torque_off"', 'on_exit = "explode"'), "bus.on_exit", "must be one of"),
    (("rate_hz = 100.0", "rate_hz = -5"), "bus.rate_hz", "must be in (0, 5000]"),
    (('realtime = "auto"', 'realtime = "always"'), "bus.realtime", "must be one of auto, on"),
    (('name = "OpenMANIPULATOR-X"', 'name = "x"\nport = "/dev/x"'), None, "unknown top-level key"),
    (("[bus]", "[bus\n"), None, "not valid TOML"),
]  # fmt: skip


@pytest.mark.parametrize("edit,key,problem", BAD, ids=[b[2] for b in BAD])
def test_bad_configs_name_file_key_and_problem(tmp_path, edit, key, problem):
    path = tmp_path / "arm.toml"
    path.write_text(_mutate(*edit))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert str(path) in msg
    if key:
        assert key in msg
    assert problem in msg


def test_limits_must_contain_a_whole_tick(tmp_path):
    """10.0°..10.01° is ticks 2161.78..2161.89, between two ticks: any integer goal lies outside
    the limits, so the file is refused instead of clamping to a tick past them."""
    path = tmp_path / "arm.toml"
    text = _mutate("min_deg = -85.943669               # -1.5 rad\nmax_deg = 80.214091",
                   "min_deg = 10.0\nmax_deg = 10.01")  # fmt: skip
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert str(path) in msg and "joints[2] (elbow).min_deg" in msg
    assert "contain no whole tick" in msg


def test_missing_and_empty_configs(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match=r"joints: needs at least one \[\[joints\]\]"):
        parse_config('[bus]\nport = "/dev/ttyUSB0"\n', tmp_path / "a.toml")
    with pytest.raises(ConfigError, match=r"joints\[0\].max_velocity_deg_s: is missing"):
        parse_config(
            '[[joints]]\nname = "a"\nservo_id = 1\nmodel = "XL430-W250"\n'
            "min_deg = -10\nmax_deg = 10\n",
            tmp_path / "a.toml",
        )


def test_config_joints_must_exist_in_the_model(tmp_path):
    sk = omx_skeleton()
    path = tmp_path / "arm.toml"
    path.write_text(_mutate('name = "wrist"', 'name = "wirst"'))
    with pytest.raises(ConfigError) as info:
        JointMap(sk, load_config(path))
    msg = str(info.value)
    assert str(path) in msg and "joints[3] (wirst).name" in msg
    assert "the model has no joint 'wirst'" in msg and "base_yaw, shoulder, elbow" in msg

    path.write_text(_mutate('name = "wrist"', 'name = "base"'))
    with pytest.raises(ConfigError, match="is fixed in the model"):
        JointMap(sk, load_config(path))

    path.write_text(_mutate('name = "gripper"', 'name = "gripper_mirror"'))
    with pytest.raises(ConfigError, match="mimics 'gripper' in the model"):
        JointMap(sk, load_config(path))

    path.write_text(_mutate("ratio_deg_per_m = 3819.718634", ""))
    with pytest.raises(ConfigError, match=r"joints\[4\] \(gripper\).ratio_deg_per_m: is missing"):
        JointMap(sk, load_config(path))


def test_save_zero_offsets_keeps_comments_and_a_backup(tmp_path):
    path = tmp_path / "arm.toml"
    original = default_toml()
    path.write_text(original)
    config = load_config(path)
    saved, backup = save_zero_offsets(config, {"shoulder": 2100, "gripper": 1990})
    assert saved == path and backup == tmp_path / "arm.toml.bak"
    assert backup.read_text() == original
    new = load_config(path)
    assert [j.zero_offset_ticks for j in new.joints] == [2048, 2100, 2048, 2048, 1990]
    text = path.read_text()
    # only the two offsets changed; every comment is still there
    changed = [
        (a, b) for a, b in zip(original.splitlines(), text.splitlines(), strict=True) if a != b
    ]
    assert len(changed) == 2 and all("zero_offset_ticks" in a for a, _ in changed)
    assert "# ticks at the rest pose" in text


def test_save_zero_offsets_refuses_offsets_that_break_the_limits(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(default_toml())
    config = load_config(path)
    with pytest.raises(ConfigError, match="outside the servo's range"):
        save_zero_offsets(config, {"base_yaw": 400})  # ±180° no longer fits in 0..4095
    assert path.read_text() == default_toml()
    assert not (tmp_path / "arm.toml.bak").exists()


def test_limits_that_fit_shrink_only_the_end_past_the_servo_range():
    from dataclasses import replace

    base = load_config().joint("base_yaw")  # -180..179.912°, zero 2048
    assert limits_that_fit(base, 2048) is None
    lo, hi = limits_that_fit(base, 1000)  # lower end would be tick -1048
    assert lo == pytest.approx(-1000 * 360 / 4096) and hi == pytest.approx(179.912109375)
    # reversed: the servo's 0..4095 is the joint's upper end
    lo, hi = limits_that_fit(replace(base, direction=-1), 1000)
    assert lo == pytest.approx(-180.0) and hi == pytest.approx(1000 * 360 / 4096)
    shoulder = load_config().joint("shoulder")
    assert limits_that_fit(shoulder, 1900) is None  # ±85.9° has room to spare


def test_save_zero_offsets_writes_narrowed_limits_and_keeps_the_old_ones_in_a_comment(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(default_toml())
    config = load_config(path)
    fit = limits_that_fit(config.joint("base_yaw"), 400)
    save_zero_offsets(config, {"base_yaw": 400}, {"base_yaw": fit})
    base = load_config(path).joint("base_yaw")
    assert base.zero_offset_ticks == 400 and base.ticks(base.min_rad) == pytest.approx(0)
    assert "min_deg = -35.15625  # narrowed by twin calibrate (was -180.0)" in path.read_text()


def test_save_zero_offsets_adds_a_missing_offset_line(tmp_path):
    path = tmp_path / "arm.toml"
    # the shoulder's line (base_yaw's ±180° leaves no room for another zero)
    path.write_text(_mutate("zero_offset_ticks = 2048\ndirection", "direction"))
    config = load_config(path)
    assert config.joint("shoulder").zero_offset_ticks == 2048  # the default
    save_zero_offsets(config, {"shoulder": 2000})
    assert load_config(path).joint("shoulder").zero_offset_ticks == 2000


def test_baud_rates_come_from_the_control_table_of_each_model():
    """One list: 4.5 Mbps (Baud Rate 7) is an XM430's rate but not an XL330's (0..6)."""
    text = default_toml().replace("baudrate = 1000000", "baudrate = 4500000")
    assert parse_config(text).baudrate == 4_500_000
    mixed = text.replace('model = "XM430-W350"', 'model = "XL330-M288"', 1)
    with pytest.raises(
        ConfigError,
        match=r"bus.baudrate: XL330-M288 \(joints\[0\] \(base_yaw\)\) "
        r"does not support 4500000 baud; it supports 9600, 57600, .*, 4000000$",
    ):
        parse_config(mixed)
