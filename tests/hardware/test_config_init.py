"""`twin config init` from a URDF, a config that names its model, and driving the
URDF arm on simulated servos (real dynamixel-sdk over a pty)."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from tests.hardware.kit import wait_until
from tests.kit import CONFIG, DESCRIPTIONS
from twin.animation.clipfile import load_clip
from twin.assets import load_model
from twin.cli.config import parse_ids
from twin.cli.main import main
from twin.errors import ConfigError
from twin.hardware.config import load_config
from twin.hardware.config_init import joint_map_text, write_joint_map
from twin.hardware.drive.joint_map import JointMap

SIX_ARM = DESCRIPTIONS / "six_arm.urdf"
REACH = DESCRIPTIONS / "six_arm_reach.json"
IDS = [11, 12, 13, 14, 15]


@pytest.fixture
def arm_dir(tmp_path):
    shutil.copy(SIX_ARM, tmp_path / "six_arm.urdf")
    (tmp_path / "configs").mkdir()
    return tmp_path


def test_config_init_writes_the_joint_map_of_the_urdf(arm_dir, capsys):
    out = arm_dir / "configs" / "arm.toml"
    assert main(["config", "init", str(arm_dir / "six_arm.urdf"), "--ids", "11-15",
                 "--out", str(out)]) == 0  # fmt: skip
    assert "5 joints (joint1=11, joint2=12, joint3=13, joint4=14, gripper=15)" in (
        capsys.readouterr().err
    )
    doc = tomllib.loads(out.read_text())
    assert doc["model"] == "../six_arm.urdf"  # relative to the config file
    joints = {j["name"]: j for j in doc["joints"]}
    assert list(joints) == ["joint1", "joint2", "joint3", "joint4", "gripper"]  # no mimic
    assert all(j["zero_offset_ticks"] == 2048 and j["direction"] == 1 for j in joints.values())
    assert all(j["model"] == "XM430-W350" for j in joints.values())
    # continuous: the servo's one turn; revolute: the URDF limits in degrees
    assert (joints["joint1"]["min_deg"], joints["joint1"]["max_deg"]) == (-180.0, 179.912109375)
    assert joints["joint2"]["max_deg"] == pytest.approx(math.degrees(1.5), abs=1e-6)
    # velocity: the URDF's (3 rad/s), or the XM430-W350's 46 rpm where the URDF allows more
    assert joints["joint2"]["max_velocity_deg_s"] == pytest.approx(math.degrees(3.0), abs=1e-5)
    assert joints["joint3"]["max_velocity_deg_s"] == pytest.approx(276.0)  # URDF: 10 rad/s
    # prismatic: an estimated ratio, marked as such in the file
    ratio = joints["gripper"]["ratio_deg_per_m"]
    assert ratio == pytest.approx(math.degrees(1 / 0.015), abs=1e-5)
    assert "ratio_deg_per_m" in next(
        line for line in out.read_text().splitlines() if "ESTIMATE" in line
    )
    assert joints["gripper"]["max_deg"] == pytest.approx(0.015 * ratio, abs=1e-5)
    # the file loads, names its model, and maps onto it
    config = load_config(out)
    assert config.model == (arm_dir / "configs" / ".." / "six_arm.urdf")
    model = load_model(config.model)
    jm = JointMap(model.skeleton, config)
    # the config never allows more than the model
    for j in config.joints:
        if j.name in model.joint_limits and j.ratio is None:
            lo, hi = model.joint_limits[j.name]
            assert lo <= j.min_rad and j.max_rad <= hi
    assert jm.names == ["joint1", "joint2", "joint3", "joint4", "gripper"]


def test_config_init_errors_name_the_joint(arm_dir):
    model = load_model(arm_dir / "six_arm.urdf")
    with pytest.raises(ConfigError, match=r"5 joint\(s\).*joint1, joint2, joint3, joint4, gripper"):
        joint_map_text(model, [1, 2, 3])
    wide = (arm_dir / "six_arm.urdf").read_text().replace('lower="-2.5" upper="2.5"',
                                                          'lower="-3.5" upper="3.5"')  # fmt: skip
    (arm_dir / "wide.urdf").write_text(wide)
    with pytest.raises(ConfigError) as err:
        joint_map_text(load_model(arm_dir / "wide.urdf"), IDS)
    assert "joint 'joint4': limits -200.54..200.54° do not fit" in str(err.value)
    with pytest.raises(ConfigError, match="unknown servo model 'XM999'"):
        joint_map_text(model, IDS, servo="XM999")
    with pytest.raises(ConfigError, match="does not support 250000 baud"):
        joint_map_text(model, IDS, servo="XL430-W250", baud=250_000)
    # another servo's top speed caps the velocities: XL430-W250, 57 rpm = 342 °/s
    text = joint_map_text(model, IDS, servo="XL430-W250")
    assert "max_velocity_deg_s = 342.0" in text and 'model = "XL430-W250"' in text
    with pytest.raises(ConfigError, match="is given twice"):
        parse_ids("11,12,11")
    out = arm_dir / "arm.toml"
    out.write_text("keep me")
    with pytest.raises(ConfigError, match="exists; pass --force"):
        write_joint_map(model, IDS, out)
    assert out.read_text() == "keep me"


def test_a_config_naming_a_missing_model_is_refused(tmp_path):
    text = (CONFIG / "openmanipulator_x.toml").read_text()
    path = tmp_path / "arm.toml"
    path.write_text('model = "nowhere.urdf"\n' + text)
    with pytest.raises(ConfigError, match=r"arm.toml: model: no such model file .*nowhere.urdf"):
        load_config(path)


def test_drive_reaches_the_clips_joint_values_on_the_simulated_servos(arm_dir):
    """config init → a HardwareSystem on the URDF rig → the servos end where the clip holds."""
    from twin.hardware.ecs_adapter import HardwareSystem
    from twin.hardware.sim import SimBusServer, make_bus

    out = write_joint_map(load_model(arm_dir / "six_arm.urdf"), IDS, arm_dir / "arm.toml")
    config = load_config(out)
    model = load_model(config.model)
    jm = JointMap(model.skeleton, config)
    clip = load_clip(REACH)
    held = np.array([math.radians(30), math.radians(20), math.radians(-25), math.radians(40), 0.01])
    expected = np.rint(jm.arrays.angles_to_ticks(held * jm.ratio))
    with SimBusServer(make_bus(IDS)) as sim:
        hw = HardwareSystem(config, model.skeleton, port=sim.device, rate_hz=100.0, latency_ms=16)
        with hw:
            hw.start()
            hw.play(clip, playhead=0.0, loop="once")
            hw.set_mode("drive")

            def arrived():
                goal = np.array([sim.bus.get(s, "Goal Position") for s in IDS])
                present = np.array([sim.bus.get(s, "Present Position") for s in IDS])
                return np.array_equal(goal, expected) and np.all(np.abs(present - goal) <= 2)

            assert wait_until(arrived, timeout=60.0), (hw.fault, hw.goal_ticks, expected)
            present = np.array([sim.bus.get(s, "Present Position") for s in IDS])
            assert hw.fault is None
    # the servos hold the clip's joint values (revolute within 0.2°, the finger 0.1 mm)
    values = jm.values_from_ticks(present)
    np.testing.assert_allclose(values[:4], held[:4], atol=math.radians(0.2))
    assert values[4] == pytest.approx(held[4], abs=1e-4)


def test_drive_cli_with_the_config_alone(arm_dir):
    out = write_joint_map(load_model(arm_dir / "six_arm.urdf"), IDS, arm_dir / "arm.toml")
    r = subprocess.run(
        [sys.executable, "-m", "twin", "drive", "--config", str(out), "--sim", "--clip",
         str(REACH), "--duration", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "driving 'reach'" in r.stdout and "torque off" in r.stdout


def test_config_init_of_the_bundled_arm_gives_the_bundled_configs_limits(tmp_path):
    out = write_joint_map(load_model(), IDS, tmp_path / "omx.toml")
    mine, bundled = load_config(out), load_config()
    assert mine.joint_names == bundled.joint_names
    np.testing.assert_allclose(mine.arrays.min_rad, bundled.arrays.min_rad, atol=1e-9)
    np.testing.assert_allclose(mine.arrays.max_rad, bundled.arrays.max_rad, atol=1e-9)
    assert mine.joint("gripper").ratio == pytest.approx(bundled.joint("gripper").ratio)


def test_joints_choose_which_get_servos(arm_dir):
    model = load_model(arm_dir / "six_arm.urdf")
    text = joint_map_text(model, [21, 22], joints=["joint3", "joint1"])
    doc = tomllib.loads(text)
    assert [(j["name"], j["servo_id"]) for j in doc["joints"]] == [("joint1", 21), ("joint3", 22)]
    with pytest.raises(ConfigError, match="--joints: 'gripper_sub' is not a joint a servo"):
        joint_map_text(model, [21], joints=["gripper_sub"])  # a mimic joint


def test_the_config_keeps_package_paths_so_it_alone_finds_the_model(tmp_path):
    """Meshes in a package elsewhere: config init records --package-path in the config,
    and a command given only the config imports the model."""
    import argparse

    from twin.cli.args import load_model_for

    shutil.copytree(
        DESCRIPTIONS / "tiny_arm_description", tmp_path / "src" / "tiny_arm_description"
    )
    shutil.copytree(DESCRIPTIONS / "tiny_arm_meshes", tmp_path / "elsewhere" / "tiny_arm_meshes")
    entry = tmp_path / "src" / "tiny_arm_description" / "urdf" / "tiny_arm.urdf.xacro"
    packages = {"tiny_arm_meshes": tmp_path / "elsewhere" / "tiny_arm_meshes"}
    model = load_model(entry, package_paths=packages)
    (tmp_path / "cfg").mkdir()
    out = write_joint_map(model, [1, 2], tmp_path / "cfg" / "arm.toml", package_paths=packages)
    doc = tomllib.loads(out.read_text())
    assert doc["package_paths"] == {"tiny_arm_meshes": "../elsewhere/tiny_arm_meshes"}
    config = load_config(out)
    args = argparse.Namespace(model=None, package_path=[])
    again = load_model_for(args, config)
    assert again.skeleton.joint_names == ["base_link", "joint1", "joint2"]
    assert len(again.meshes) == 3
    bad = out.read_text().replace("../elsewhere/tiny_arm_meshes", "../nowhere")
    out.write_text(bad)
    with pytest.raises(ConfigError, match=r"package_paths.tiny_arm_meshes: no such folder"):
        load_config(out)
