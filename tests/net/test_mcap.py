"""MCAP recordings of joint states as ROS 2 messages, and their replay."""

import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader

from tests.net.kit import decode_joint_state
from twin.net import rmw
from twin.net.recording import McapRecorder, RecordingError, clip_from_mcap

KINDS = {"shoulder": "revolute", "gripper": "prismatic"}


def test_recorder_writes_ros2_messages_a_plain_reader_decodes(tmp_path):
    path = tmp_path / "run.mcap"
    rec = McapRecorder(path)
    for k in range(5):
        t = 1_000_000_000 + k * 10_000_000
        cdr = rmw.joint_state_bytes(["shoulder", "gripper"], [0.1 * k, 0.001 * k], t)
        rec.write("/twin/commanded_joint_states", cdr, t, t)
        rec.write("/joint_states", cdr, t, t)
    assert not path.exists()  # written beside, moved into place when finished
    rec.close()
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "ros2"
        msgs = list(reader.iter_messages())
    assert len(msgs) == 10
    schema, channel, message = msgs[0]
    assert schema.name == "sensor_msgs/msg/JointState" and schema.encoding == "ros2msg"
    assert channel.message_encoding == "cdr"
    assert decode_joint_state(message.data)["names"] == ["shoulder", "gripper"]
    clip = clip_from_mcap(path, KINDS)
    assert clip.duration == pytest.approx(0.04)
    np.testing.assert_allclose(clip.tracks["shoulder"].values, [0, 0.1, 0.2, 0.3, 0.4])


def test_bad_recordings_are_clear_errors(tmp_path):
    with pytest.raises(RecordingError, match="no such file"):
        clip_from_mcap(tmp_path / "missing.mcap", KINDS)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordingError, match="not a readable MCAP"):
        clip_from_mcap(junk, KINDS)
    with pytest.raises(RecordingError, match="must end in .mcap"):
        McapRecorder(tmp_path / "x.bag")


def test_record_then_replay_from_the_command_line(tmp_path):
    path = tmp_path / "arm.mcap"
    out = subprocess.run(
        [sys.executable, "-m", "twin", "record", "--sim", "--mcap", str(path),
         "--duration", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "joint states" in out.stdout and path.exists()
    with open(path, "rb") as f:
        msgs = list(make_reader(f).iter_messages(topics=["/joint_states"]))
    assert len(msgs) > 10
    assert decode_joint_state(msgs[-1][2].data)["names"][:2] == ["base_yaw", "shoulder"]
    out = subprocess.run(
        [sys.executable, "-m", "twin", "drive", "--sim", "--from-mcap", str(path),
         "--duration", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert f"driving '{path.stem}'" in out.stdout
