"""Clips: keyframe tracks per joint, as data, with their validation and editing.

A Track holds one joint's keyframe times (seconds, strictly increasing) and any of
translation / rotation (x, y, z, w) / scale values, in the joint's local frame, as
glTF and three.js keep them; or joint values (an angle in radians about a revolute
joint's axis, or a distance in metres along a prismatic one, relative to rest),
which the sampler turns into rotations or translations with the skeleton.

Sampling lives in twin.animation.sampler (ClipSampler, sampler_for)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from twin.animation.skeleton import JointType, Pose, Skeleton
from twin.errors import TwinError
from twin.math import quat_normalize, slerp


class Interpolation(StrEnum):
    """How a track's values run between keyframes."""

    SLERP = "slerp"
    LERP = "lerp"
    STEP = "step"


class ValueKind(StrEnum):
    """What a track's joint values are: an angle (revolute) or a position (prismatic)."""

    ANGLE = "angle"
    POSITION = "position"

    @classmethod
    def of(cls, joint_type: str) -> ValueKind:
        """The kind of value a joint of joint_type takes."""
        return cls.POSITION if joint_type == JointType.PRISMATIC else cls.ANGLE


INTERPOLATIONS = tuple(i.value for i in Interpolation)
CHANNELS = ("translations", "rotations", "scales")
CHANNEL_WIDTH = {"translations": 3, "rotations": 4, "scales": 3}


class ClipError(TwinError):
    """A clip or an edit of it is invalid."""


@dataclass
class Track:
    times: np.ndarray
    translations: np.ndarray | None = None
    rotations: np.ndarray | None = None
    scales: np.ndarray | None = None
    interpolation: str | None = None
    values: np.ndarray | None = None
    value_kind: str | None = None  # a ValueKind, with values

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float).reshape(-1)
        k = len(self.times)
        if k < 1:
            raise ClipError("a track needs at least one keyframe")
        if not np.all(np.isfinite(self.times)):
            raise ClipError("keyframe times must be finite numbers")
        if np.any(np.diff(self.times) <= 0):
            raise ClipError("keyframe times must be strictly increasing")
        for name in CHANNELS:
            values = getattr(self, name)
            if values is None:
                continue
            values = np.asarray(values, dtype=float).reshape(k, CHANNEL_WIDTH[name])
            if not np.all(np.isfinite(values)):
                raise ClipError(f"{name} contain NaN or infinite values")
            if name == "rotations":
                values = quat_normalize(values)
            setattr(self, name, values)
        if self.values is not None:
            self.values = np.asarray(self.values, dtype=float).reshape(k)
            if not np.all(np.isfinite(self.values)):
                raise ClipError("joint values contain NaN or infinite values")
            if self.value_kind not in tuple(ValueKind):
                raise ClipError("joint values need value_kind 'angle' or 'position'")
            self.value_kind = ValueKind(self.value_kind)
            if self.rotations is not None or self.translations is not None:
                raise ClipError("a track has joint values or rotations/translations, not both")
        if all(getattr(self, c) is None for c in CHANNELS + ("values",)):
            raise ClipError("a track needs translations, rotations, scales or joint values")
        if self.interpolation is not None and self.interpolation not in INTERPOLATIONS:
            raise ClipError(
                f"unknown interpolation {self.interpolation!r}; use one of {INTERPOLATIONS}"
            )
        if self.interpolation is not None:
            self.interpolation = Interpolation(self.interpolation)

    def channels(self) -> list[str]:
        return [c for c in CHANNELS + ("values",) if getattr(self, c) is not None]

    def with_arrays(self, times, **arrays) -> Track:
        return Track(times, interpolation=self.interpolation, value_kind=self.value_kind, **arrays)

    def resolved(self, skeleton: Skeleton, joint: str) -> Track:
        """This track with joint values turned into the joint's rotations or translations."""
        if self.values is None:
            return self
        j = skeleton.index(joint)
        kind = skeleton.joint_types[j]
        want = JointType.REVOLUTE if self.value_kind == ValueKind.ANGLE else JointType.PRISMATIC
        if kind != want:
            raise ClipError(
                f"track {joint!r} gives {self.value_kind} values but the model's joint is {kind}"
            )
        values = np.zeros((len(self.times), skeleton.joint_count))
        values[:, j] = self.values
        pose = skeleton.pose_from_values(values)
        if kind == JointType.REVOLUTE:
            return Track(
                self.times,
                rotations=pose.rotations[:, j],
                scales=self.scales,
                interpolation=self.interpolation,
            )
        return Track(
            self.times,
            translations=pose.translations[:, j],
            scales=self.scales,
            interpolation=self.interpolation,
        )


@dataclass
class Clip:
    name: str
    tracks: dict[str, Track]
    interpolation: str = Interpolation.SLERP
    version: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ClipError(
                f"unknown interpolation {self.interpolation!r}; use one of {INTERPOLATIONS}"
            )
        self.interpolation = Interpolation(self.interpolation)

    @property
    def duration(self) -> float:
        if not self.tracks:
            return 0.0
        return float(max(t.times[-1] for t in self.tracks.values()))

    def keyframe_times(self) -> np.ndarray:
        """Every time at which some track has a keyframe, sorted."""
        if not self.tracks:
            return np.zeros(0)
        return np.unique(np.concatenate([t.times for t in self.tracks.values()]))

    def touch(self) -> None:
        """Mark the clip changed, so samplers repack it."""
        self.version += 1

    # Editing: a keyframe is a time across all tracks (the GUI's and recorder's view).

    def set_key(self, joint: str, time: float, value_kind: str = ValueKind.ANGLE, **values) -> None:
        """Add or replace one joint's key at time.

        values: translation, rotation, scale, or value (a joint value; value_kind
        says "angle" or "position" when this creates the track)."""
        time = float(time)
        track = self.tracks.get(joint)
        if track is None:
            # channel name -> its one key; Any, as **given also fills Track's str fields
            given: dict[str, Any] = {
                _channel(k): np.asarray(v, float)[None] for k, v in values.items()
            }
            kind = value_kind if "value" in values else None
            self.tracks[joint] = Track(np.array([time]), value_kind=kind, **given)
            self.touch()
            return
        times = track.times
        hit = np.flatnonzero(np.isclose(times, time, atol=1e-9))
        arrays = {c: getattr(track, c) for c in track.channels()}
        for key in values:
            if _channel(key) not in CHANNELS + ("values",):
                raise ClipError(f"unknown key channel {key!r}")
        if hit.size:
            i = int(hit[0])
            for key, value in values.items():
                arr = arrays.get(_channel(key))
                if arr is None:
                    raise ClipError(f"track {joint!r} has no {key} channel")
                arr[i] = value
            new_times = times
        else:
            i = int(np.searchsorted(times, time))
            new_times = np.insert(times, i, time)
            for c, arr in arrays.items():
                key_value = values.get(_key(c))
                fill = key_value if key_value is not None else _sample_track(track, c, time)
                arrays[c] = np.insert(arr, i, fill, axis=0)
        self.tracks[joint] = track.with_arrays(new_times, **arrays)
        self.touch()

    def insert_keyframe(self, time: float, pose: Pose, skeleton: Skeleton) -> None:
        """Key every track's channels at time from pose (the 'add from current pose')."""
        joint_values = skeleton.joint_values(pose)
        for joint, track in list(self.tracks.items()):
            j = skeleton.index(joint)
            keys = {
                _key(c): joint_values[j] if c == "values" else getattr(pose, c)[j]
                for c in track.channels()
            }
            self.set_key(joint, time, **keys)

    def delete_keyframe(self, time: float) -> None:
        """Delete the keyframe at time from every track that has it (all or none)."""
        edited = {}
        for joint, track in self.tracks.items():
            keep = ~np.isclose(track.times, time, atol=1e-9)
            if keep.all():
                continue
            if not keep.any():
                raise ClipError(f"cannot delete the only keyframe of track {joint!r}")
            arrays = {c: getattr(track, c)[keep] for c in track.channels()}
            edited[joint] = track.with_arrays(track.times[keep], **arrays)
        self.tracks.update(edited)
        self.touch()

    def move_keyframe(self, old: float, new: float) -> None:
        """Move the keyframe at time old to time new on every track that has it (all or
        none)."""
        if new < 0:
            raise ClipError("keyframe times cannot be negative")
        edited = {}
        for joint, track in self.tracks.items():
            hit = np.flatnonzero(np.isclose(track.times, old, atol=1e-9))
            if not hit.size:
                continue
            times = track.times.copy()
            times[hit[0]] = new
            order = np.argsort(times, kind="stable")
            if np.any(np.diff(times[order]) <= 0):
                raise ClipError(f"track {joint!r} already has a keyframe at {new:g} s")
            arrays = {c: getattr(track, c)[order] for c in track.channels()}
            edited[joint] = track.with_arrays(times[order], **arrays)
        self.tracks.update(edited)
        self.touch()


def _channel(key: str) -> str:
    """Keyword of set_key (translation, rotation, scale, value) to Track attribute."""
    return f"{key}s"


def _key(channel: str) -> str:
    return channel[:-1]


def _sample_track(track: Track, channel: str, time: float) -> np.ndarray:
    """One channel of one track at time, interpolated linearly (new-key fill value)."""
    times = track.times
    values = getattr(track, channel)
    if channel == "rotations":
        i = int(np.clip(np.searchsorted(times, time) - 1, 0, len(times) - 1))
        j = min(i + 1, len(times) - 1)
        u = 0.0 if j == i else float(np.clip((time - times[i]) / (times[j] - times[i]), 0, 1))
        return slerp(values[i], values[j], u)
    if values.ndim == 1:
        return np.interp(time, times, values)
    return np.stack([np.interp(time, times, values[:, c]) for c in range(values.shape[1])])


def _examples(names, most: int = 3) -> str:
    names = list(names)
    shown = ", ".join(names[:most])
    return shown + (f", … ({len(names) - most} more)" if len(names) > most else "")


def clip_mismatch(clip: Clip, skeleton: Skeleton, missing: list[str]) -> str:
    """A short refusal of a clip for joints the skeleton lacks: how many match, a few
    examples of each side, where to look (not a list of every joint)."""
    matched = len(clip.tracks) - len(missing)
    return (
        f"clip {clip.name!r} animates joints the model lacks: {_examples(missing)} "
        f"({matched} of its {len(clip.tracks)} joints are in the model, whose "
        f"{skeleton.joint_count} joints are e.g. {_examples(skeleton.joint_names)}; "
        "`twin model show FILE` lists a model's joints and clips)"
    )
