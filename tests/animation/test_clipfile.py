import json
import os

import numpy as np
import pytest

from twin.animation import ClipSampler
from twin.animation.clipfile import (
    ClipFileError,
    default_clip_path,
    load_clip,
    save_clip,
)

GOOD = {
    "format": "twin-clip",
    "version": 1,
    "name": "t",
    "units": {"time": "s", "angle": "deg", "length": "m"},
    "interpolation": "slerp",
    "tracks": {
        "shoulder": {"times": [0, 1, 2], "angle": [0, 90, 0]},
        "finger": {"times": [0, 2], "position": [0, 0.01]},
        "base": {"times": [0], "rotation": [[0, 0, 0, 1]], "interpolation": "step"},
    },
}


def write(tmp_path, doc, name="c.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_degrees_in_file_radians_in_code(tmp_path, arm_skeleton):
    clip = load_clip(write(tmp_path, GOOD))
    assert np.allclose(clip.tracks["shoulder"].values, [0, np.pi / 2, 0])
    v = arm_skeleton.joint_values(ClipSampler(clip, arm_skeleton).sample(0.5))
    assert np.isclose(np.degrees(v[arm_skeleton.index("shoulder")]), 45)


def test_save_load_round_trip(tmp_path, arm_skeleton):
    clip = load_clip(write(tmp_path, GOOD))
    clip.set_key("shoulder", 1.5, value=np.radians(30))
    out = save_clip(clip, tmp_path / "saved.json")
    again = load_clip(out)
    assert again.tracks.keys() == clip.tracks.keys()
    for name, track in clip.tracks.items():
        for channel in track.channels():
            assert np.allclose(getattr(again.tracks[name], channel), getattr(track, channel))
    text = out.read_text()
    assert '"angle": [0.0, 90.0, 30.0, 0.0]' in text  # degrees, one line per list


def test_default_clip_loads():
    clip = load_clip()
    assert clip.duration > 0 and default_clip_path().is_file()
    assert {"base_yaw", "shoulder", "elbow", "wrist", "gripper"} <= set(clip.tracks)


@pytest.mark.parametrize(
    "mutate, key, problem",
    [
        (lambda d: d.update(format="other"), "format", "expected 'twin-clip'"),
        (lambda d: d.update(version=7), "version", "unsupported version"),
        (lambda d: d["units"].update(angle="grad"), "units.angle", "'deg' or 'rad'"),
        (lambda d: d.update(interpolation="cubic"), "interpolation", "must be one of"),
        (lambda d: d.update(tracks={}), "tracks", "non-empty"),
        (lambda d: d["tracks"]["shoulder"].pop("times"), "tracks.shoulder.times", "missing"),
        (lambda d: d["tracks"]["shoulder"].update(times=[0, 2, 1]), "tracks.shoulder.times",
         "strictly increasing"),
        (lambda d: d["tracks"]["shoulder"].update(angle=[0, 1]), "tracks.shoulder.angle",
         "expected shape (3,)"),
        (lambda d: d["tracks"]["shoulder"].update(angle=[0, "x", 1]), "tracks.shoulder.angle",
         "must be numbers"),
        (lambda d: d["tracks"]["shoulder"].update(spin=1), "tracks.shoulder", "unknown key"),
        (lambda d: d["tracks"]["base"].update(rotation=[[0, 0, 0, 0]]), "tracks.base.rotation",
         "zero length"),
        (lambda d: d["tracks"]["finger"].update(times=[-1, 2]), "tracks.finger.times", "≥ 0"),
    ],
)  # fmt: skip
def test_bad_clip_files_name_file_key_and_problem(tmp_path, mutate, key, problem):
    doc = json.loads(json.dumps(GOOD))
    mutate(doc)
    path = write(tmp_path, doc)
    with pytest.raises(ClipFileError) as info:
        load_clip(path)
    msg = str(info.value)
    assert str(path) in msg and key in msg and problem in msg


def test_unreadable_files(tmp_path):
    with pytest.raises(ClipFileError, match="no such clip file"):
        load_clip(tmp_path / "missing.json")
    with pytest.raises(ClipFileError, match=r"not valid JSON \(line 1"):
        load_clip(write(tmp_path, "{nope"))
    with pytest.raises(ClipFileError, match="NaN"):
        load_clip(write(tmp_path, json.dumps(GOOD).replace("90", "NaN")))


def test_failed_save_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = write(tmp_path, GOOD, "keep.json")
    before = path.read_bytes()
    clip = load_clip(path)
    clip.set_key("shoulder", 0.5, value=1.0)

    def crash(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", crash)  # the crash happens mid-save
    with pytest.raises(OSError, match="disk full"):
        save_clip(clip, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.json"]  # no temp file left


def test_save_keeps_the_file_mode(tmp_path, arm_skeleton):
    path = write(tmp_path, GOOD, "shared.json")
    path.chmod(0o644)
    save_clip(load_clip(path), path)
    assert path.stat().st_mode & 0o777 == 0o644
    fresh = save_clip(load_clip(path), tmp_path / "new.json")
    assert fresh.stat().st_mode & 0o044  # readable by others, as the umask allows
