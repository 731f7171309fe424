"""Clip files: human-editable JSON in config/clips/.

    {
      "format": "twin-clip", "version": 1,
      "name": "wave",
      "units": {"time": "s", "angle": "deg", "length": "m"},
      "interpolation": "slerp",                  # slerp | lerp | step
      "tracks": {
        "shoulder": {"times": [0, 1.5], "angle": [0, -30]},      # about the joint's axis
        "gripper":  {"times": [0, 1.0], "position": [0, 0.01]},  # along a sliding joint
        "other":    {"times": [0], "rotation": [[0, 0, 0, 1]],   # local (x, y, z, w)
                     "translation": [[0, 0.1, 0]], "scale": [[1, 1, 1]],
                     "interpolation": "step"}
      }
    }

Angles are in degrees in the file ("units" says so) and radians in code. Loading
validates everything and names the file, the key and the problem."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from twin.animation.clip import INTERPOLATIONS, Clip, ClipError, Interpolation, Track, ValueKind
from twin.errors import ConfigFileError
from twin.fileio import atomic_write_text
from twin.paths import data_path

FORMAT = "twin-clip"
VERSION = 1
UNITS = {"time": "s", "angle": "deg", "length": "m"}
_TRACK_KEYS = {"times", "angle", "position", "rotation", "translation", "scale", "interpolation"}

CLIPS_DIR = data_path("config", "clips")


def default_clip_path() -> Path:
    return CLIPS_DIR / "wave.json"


class ClipFileError(ConfigFileError):
    unnamed = "<clip>"


def load_clip(path: str | Path | None = None) -> Clip:
    path = Path(path) if path is not None else default_clip_path()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ClipFileError(path, None, "no such clip file") from None
    except OSError as exc:
        raise ClipFileError(path, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ClipFileError(
            path,
            None,
            "not a twin clip (JSON text) but a binary file; a model's own clips are "
            "played by name (--clip NAME with --model FILE; `twin model show FILE` lists them)",
        ) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ClipFileError(path, None, f"not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return clip_from_dict(doc, path)


def clip_from_dict(doc, path="<clip>") -> Clip:
    def fail(key, problem):
        raise ClipFileError(path, key, problem)

    if not isinstance(doc, dict):
        fail(None, "the top level must be a JSON object")
    if doc.get("format", FORMAT) != FORMAT:
        fail("format", f"expected {FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("version", VERSION) != VERSION:
        fail("version", f"unsupported version {doc.get('version')!r}; this twin reads {VERSION}")
    units = doc.get("units", UNITS)
    if not isinstance(units, dict):
        fail("units", "must be an object like " + json.dumps(UNITS))
    angle_unit = units.get("angle", "deg")
    if angle_unit not in ("deg", "rad"):
        fail("units.angle", f"must be 'deg' or 'rad', got {angle_unit!r}")
    if units.get("time", "s") != "s":
        fail("units.time", "must be 's'")
    if units.get("length", "m") != "m":
        fail("units.length", "must be 'm'")
    to_rad = math.pi / 180.0 if angle_unit == "deg" else 1.0
    interpolation = doc.get("interpolation", Interpolation.SLERP)
    if interpolation not in INTERPOLATIONS:
        fail("interpolation", f"must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}")
    tracks_doc = doc.get("tracks")
    if not isinstance(tracks_doc, dict) or not tracks_doc:
        fail("tracks", "must be a non-empty object of joint name → track")
    tracks = {}
    for joint, td in tracks_doc.items():
        key = f"tracks.{joint}"
        if not isinstance(td, dict):
            fail(key, "must be an object with 'times' and values")
        unknown = set(td) - _TRACK_KEYS
        if unknown:
            fail(key, f"unknown key(s) {', '.join(sorted(unknown))}; allowed: "
                 f"{', '.join(sorted(_TRACK_KEYS))}")  # fmt: skip
        times = _numbers(td.get("times"), f"{key}.times", fail, ndim=1)
        if len(times) == 0:
            fail(f"{key}.times", "needs at least one keyframe time")
        if np.any(times < 0):
            fail(f"{key}.times", "times must be ≥ 0 seconds")
        if np.any(np.diff(times) <= 0):
            fail(f"{key}.times", "times must be strictly increasing")
        k = len(times)
        arrays: dict[str, Any] = {}  # Track's keywords: arrays, and value_kind a str
        if "angle" in td and "position" in td:
            fail(key, "give 'angle' (revolute) or 'position' (prismatic), not both")
        if "angle" in td:
            arrays["values"] = _numbers(td["angle"], f"{key}.angle", fail, shape=(k,)) * to_rad
            arrays["value_kind"] = ValueKind.ANGLE
        if "position" in td:
            arrays["values"] = _numbers(td["position"], f"{key}.position", fail, shape=(k,))
            arrays["value_kind"] = ValueKind.POSITION
        for name, width in (("rotation", 4), ("translation", 3), ("scale", 3)):
            if name in td:
                arrays[f"{name}s"] = _numbers(td[name], f"{key}.{name}", fail, shape=(k, width))
        if "rotations" in arrays and np.any(np.linalg.norm(arrays["rotations"], axis=1) < 1e-6):
            fail(f"{key}.rotation", "a quaternion of zero length is not a rotation")
        interp = td.get("interpolation")
        if interp is not None and interp not in INTERPOLATIONS:
            fail(f"{key}.interpolation", f"must be one of {', '.join(INTERPOLATIONS)}")
        try:
            tracks[joint] = Track(times, interpolation=interp, **arrays)
        except ClipError as exc:
            fail(key, str(exc))
    name = doc.get("name", Path(str(path)).stem)
    if not isinstance(name, str):
        fail("name", "must be a string")
    return Clip(name, tracks, Interpolation(interpolation))


def _numbers(value, key, fail, ndim=None, shape=None) -> np.ndarray:
    if value is None:
        fail(key, "is missing")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        fail(key, "must be numbers (lists of equal length)")
    if ndim is not None and arr.ndim != ndim:
        fail(key, f"must be a list of numbers, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        fail(key, f"expected shape {shape} (one entry per keyframe time), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        fail(key, "contains NaN or infinity")
    return arr


def clip_to_dict(clip: Clip) -> dict:
    def nums(a, scale=1.0):
        return [round(float(x) * scale, 9) for x in np.asarray(a).reshape(-1)]

    def rows(a):
        return [nums(r) for r in np.asarray(a)]

    tracks = {}
    for joint, t in clip.tracks.items():
        td: dict = {"times": nums(t.times)}
        if t.values is not None:
            if t.value_kind == ValueKind.ANGLE:
                td["angle"] = nums(t.values, 180.0 / math.pi)
            else:
                td["position"] = nums(t.values)
        if t.rotations is not None:
            td["rotation"] = rows(t.rotations)
        if t.translations is not None:
            td["translation"] = rows(t.translations)
        if t.scales is not None:
            td["scale"] = rows(t.scales)
        if t.interpolation:
            td["interpolation"] = str(t.interpolation)
        tracks[joint] = td
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": clip.name,
        "units": dict(UNITS),
        "interpolation": str(clip.interpolation),
        "tracks": tracks,
    }


def dumps_clip(clip: Clip) -> str:
    """JSON text with one keyframe list per line: readable and diff-friendly."""
    doc = clip_to_dict(clip)
    text = json.dumps(doc, indent=2)
    # collapse innermost number lists onto one line
    return (
        re.sub(
            r"\[\s+([-0-9.e,\s]+?)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text
        )
        + "\n"
    )


def save_clip(clip: Clip, path: str | Path) -> Path:
    """Save atomically: the previous file stays intact if anything fails."""
    text = dumps_clip(clip)
    clip_from_dict(json.loads(text), path)  # never write what we could not read back
    return atomic_write_text(path, text)
