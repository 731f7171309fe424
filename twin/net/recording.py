"""Joint states as ROS 2 messages in MCAP files, which Foxglove and `ros2 bag` read.

McapRecorder writes CDR-encoded sensor_msgs/msg/JointState messages (the bytes on the
wire, or freshly serialised ones) on /joint_states and /twin/commanded_joint_states with
their ros2msg schema; clip_from_mcap() reads one back (mcap-ros2-support decodes it) as
a clip of joint values, for `twin drive --from-mcap`."""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.writer import CompressionType, Writer

from twin.animation.clip import Clip, Interpolation, Track, ValueKind
from twin.errors import TwinError
from twin.net import rmw, topics


class RecordingError(TwinError):
    pass


class McapRecorder:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.suffix.lower() != ".mcap":
            raise RecordingError(f"--mcap {path}: the file name must end in .mcap")
        self.partial = self.path.with_name(self.path.name + ".partial")
        try:
            self._file = open(self.partial, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise RecordingError(f"--mcap {path}: cannot write: {exc}") from None
        self._writer = Writer(self._file, compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library="twin")
        self._lock = threading.Lock()
        self._channels: dict[str, int] = {}
        self.count = 0
        mtype = rmw.JOINT_STATE
        text, _ = rmw.TYPESTORE.generate_msgdef(mtype.name, ros_version=2)
        self._schema = self._writer.register_schema(mtype.name, "ros2msg", text.encode())

    def _channel(self, topic: str) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(topic, "cdr", self._schema)
        return self._channels[topic]

    def write(self, topic: str, cdr: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        with self._lock:
            ch = self._channel(topic)
            self.count += 1
            self._writer.add_message(ch, log_time_ns, cdr, publish_time_ns, self.count)

    def close(self) -> Path:
        """Finish the file (summary, index) and move it into place."""
        with self._lock:
            self._writer.finish()
            self._file.flush()
            import os

            os.fsync(self._file.fileno())
            self._file.close()
            self.partial.replace(self.path)
        return self.path


def clip_from_mcap(path: str | Path, joint_types: Mapping[str, str]) -> Clip:
    """The commanded joint states of a recording (the measured ones when it has none) as a
    clip of joint values over the recording's time."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    found: dict[str, list] = {topics.COMMANDED[0]: [], topics.JOINT_STATES[0]: []}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages(topics=list(found)):
                found[channel.topic].append((message.log_time, decoded))
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except (McapError, OSError, ValueError, KeyError) as exc:
        raise RecordingError(f"{path}: not a readable MCAP recording: {exc}") from None
    topic = topics.COMMANDED[0] if found[topics.COMMANDED[0]] else topics.JOINT_STATES[0]
    rows = found[topic]
    if len(rows) < 2:
        raise RecordingError(f"{path}: fewer than two joint states on {topic}; nothing to replay")
    names = list(rows[0][1].name)
    unknown = [n for n in names if n not in joint_types]
    if unknown:
        raise RecordingError(f"{path}: joints {', '.join(unknown)} are not in the model")
    times = np.array([t for t, _ in rows], dtype=np.int64)
    values = np.array([np.asarray(m.position, dtype=float) for _, m in rows])
    keep = np.concatenate([[True], np.diff(times) > 0])  # strictly increasing key times
    t = (times[keep] - times[0]) * 1e-9
    values = values[keep]
    if values.shape[1] != len(names) or not np.all(np.isfinite(values)):
        raise RecordingError(f"{path}: joint states with missing or non-finite positions")
    tracks = {
        name: Track(
            t,
            values=values[:, k],
            value_kind=ValueKind.of(joint_types[name]),
        )
        for k, name in enumerate(names)
    }
    return Clip(path.stem, tracks, Interpolation.LERP)
