"""Clips: keyframe tracks per joint (data), and their vectorised sampling.

A Track holds one joint's keyframe times (seconds, strictly increasing) and any of
translation / rotation (x, y, z, w) / scale values, in the joint's local frame, as
glTF and three.js keep them. A ClipSampler packs all tracks of a clip, bound to a
skeleton, into flat arrays so that sampling every joint, or many instances at
different times, is a handful of numpy calls with no per-joint loop."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.animation.skeleton import Pose, Skeleton
from twin.errors import TwinError
from twin.math import nlerp, quat_normalize, slerp

INTERPOLATIONS = ("slerp", "lerp", "step")
CHANNELS = ("translations", "rotations", "scales")
_WIDTH = {"translations": 3, "rotations": 4, "scales": 3}


class ClipError(TwinError):
    """A clip or an edit of it is invalid."""


@dataclass
class Track:
    times: np.ndarray
    translations: np.ndarray | None = None
    rotations: np.ndarray | None = None
    scales: np.ndarray | None = None
    interpolation: str | None = None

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
            values = np.asarray(values, dtype=float).reshape(k, _WIDTH[name])
            if not np.all(np.isfinite(values)):
                raise ClipError(f"{name} contain NaN or infinite values")
            if name == "rotations":
                values = quat_normalize(values)
            setattr(self, name, values)
        if all(getattr(self, c) is None for c in CHANNELS):
            raise ClipError("a track needs translations, rotations or scales")
        if self.interpolation is not None and self.interpolation not in INTERPOLATIONS:
            raise ClipError(
                f"unknown interpolation {self.interpolation!r}; use one of {INTERPOLATIONS}"
            )

    def channels(self) -> list[str]:
        return [c for c in CHANNELS if getattr(self, c) is not None]


@dataclass
class Clip:
    name: str
    tracks: dict[str, Track]
    interpolation: str = "slerp"
    version: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise ClipError(
                f"unknown interpolation {self.interpolation!r}; use one of {INTERPOLATIONS}"
            )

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

    def set_key(self, joint: str, time: float, **values) -> None:
        """Add or replace one joint's key at time (values: translation/rotation/scale)."""
        time = float(time)
        track = self.tracks.get(joint)
        if track is None:
            given = {f"{k}s": np.asarray(v, float)[None] for k, v in values.items()}
            self.tracks[joint] = Track(np.array([time]), **given)
            self.touch()
            return
        times = track.times
        hit = np.flatnonzero(np.isclose(times, time, atol=1e-9))
        arrays = {c: getattr(track, c) for c in track.channels()}
        for key, value in values.items():
            if f"{key}s" not in CHANNELS:
                raise ClipError(f"unknown key channel {key!r}")
        if hit.size:
            i = int(hit[0])
            for key, value in values.items():
                arr = arrays.get(f"{key}s")
                if arr is None:
                    raise ClipError(f"track {joint!r} has no {key} channel")
                arr[i] = value
            new_times = times
        else:
            i = int(np.searchsorted(times, time))
            new_times = np.insert(times, i, time)
            for c, arr in arrays.items():
                given = values.get(c[:-1])
                fill = given if given is not None else self._sample_track(track, c, time)
                arrays[c] = np.insert(arr, i, fill, axis=0)
        self.tracks[joint] = Track(new_times, interpolation=track.interpolation, **arrays)
        self.touch()

    def insert_keyframe(self, time: float, pose: Pose, skeleton: Skeleton) -> None:
        """Key every track's channels at time from pose (the 'add from current pose')."""
        for joint, track in list(self.tracks.items()):
            j = skeleton.index(joint)
            values = {c[:-1]: getattr(pose, c)[j] for c in track.channels()}
            self.set_key(joint, time, **values)

    def delete_keyframe(self, time: float) -> None:
        for joint, track in list(self.tracks.items()):
            keep = ~np.isclose(track.times, time, atol=1e-9)
            if keep.all():
                continue
            if not keep.any():
                raise ClipError(f"cannot delete the only keyframe of track {joint!r}")
            arrays = {c: getattr(track, c)[keep] for c in track.channels()}
            self.tracks[joint] = Track(track.times[keep], interpolation=track.interpolation, **arrays)
        self.touch()

    def move_keyframe(self, old: float, new: float) -> None:
        """Move the keyframe at time old to time new on every track that has it."""
        if new < 0:
            raise ClipError("keyframe times cannot be negative")
        for joint, track in list(self.tracks.items()):
            hit = np.flatnonzero(np.isclose(track.times, old, atol=1e-9))
            if not hit.size:
                continue
            times = track.times.copy()
            times[hit[0]] = new
            order = np.argsort(times, kind="stable")
            if np.any(np.diff(times[order]) <= 0):
                raise ClipError(f"track {joint!r} already has a keyframe at {new:g} s")
            arrays = {c: getattr(track, c)[order] for c in track.channels()}
            self.tracks[joint] = Track(times[order], interpolation=track.interpolation, **arrays)
        self.touch()

    def _sample_track(self, track: Track, channel: str, time: float) -> np.ndarray:
        single = Clip(self.name, {"_": track}, self.interpolation)
        sampler = ClipSampler(single, None)
        return sampler.sample_channel(channel, np.array([time]))[0, 0]


class ClipSampler:
    """A clip packed for vectorised sampling, bound to a skeleton's joint order.

    Keys of all tracks of one channel are concatenated into one sorted array by
    offsetting each track's times by track_index × span, so one searchsorted
    finds every track's segment at once."""

    def __init__(self, clip: Clip, skeleton: Skeleton | None):
        self.clip = clip
        self.skeleton = skeleton
        self.version = clip.version
        names = list(clip.tracks)
        if skeleton is not None:
            missing = [n for n in names if n not in skeleton.joint_names]
            if missing:
                raise ClipError(
                    f"clip {clip.name!r} animates joints the model lacks: {', '.join(missing)}; "
                    f"model joints: {', '.join(skeleton.joint_names)}"
                )
        self._packs = {}
        for channel in CHANNELS:
            tracks = [(n, t) for n, t in clip.tracks.items() if getattr(t, channel) is not None]
            if tracks:
                self._packs[channel] = self._pack(channel, tracks)

    def _pack(self, channel: str, tracks):
        all_times = np.concatenate([t.times for _, t in tracks])
        span = float(all_times.max() - min(0.0, all_times.min())) + 1.0
        starts, ends, keys, values, modes = [], [], [], [], []
        offset = 0
        for i, (_, t) in enumerate(tracks):
            k = len(t.times)
            starts.append(offset)
            ends.append(offset + k - 1)
            keys.append(t.times + i * span)
            values.append(getattr(t, channel))
            modes.append(INTERPOLATIONS.index(t.interpolation or self.clip.interpolation))
            offset += k
        joints = (
            self.skeleton.indices([n for n, _ in tracks])
            if self.skeleton is not None
            else np.arange(len(tracks))
        )
        return {
            "span": span,
            "row": np.arange(len(tracks)) * span,
            "start": np.array(starts),
            "end": np.array(ends),
            "keys": np.concatenate(keys),
            "times": all_times,
            "values": np.concatenate(values),
            "mode": np.array(modes),
            "joints": joints,
        }

    def sample_channel(self, channel: str, times: np.ndarray) -> np.ndarray:
        """Values (N, T, width) of one channel's T tracks at N times."""
        p = self._packs[channel]
        times = np.asarray(times, dtype=float).reshape(-1, 1)
        first = p["times"][p["start"]]
        last = p["times"][p["end"]]
        t = np.clip(times, first, last)
        i0 = np.searchsorted(p["keys"], t + p["row"], side="right") - 1
        i0 = np.clip(i0, p["start"], p["end"])
        i1 = np.minimum(i0 + 1, p["end"])
        t0 = p["times"][i0]
        t1 = p["times"][i1]
        dt = t1 - t0
        u = np.where(dt > 0, (t - t0) / np.where(dt > 0, dt, 1.0), 0.0)
        mode = p["mode"]
        u = np.where(mode == 2, 0.0, u)  # step holds the earlier key
        v0 = p["values"][i0]
        v1 = p["values"][i1]
        if channel == "rotations":
            out = slerp(v0, v1, u)
            lerp_rows = mode == 1
            if lerp_rows.any():
                out[:, lerp_rows] = nlerp(v0[:, lerp_rows], v1[:, lerp_rows], u[:, lerp_rows])
            return out
        return v0 + (v1 - v0) * u[..., None]

    def sample(self, time: float) -> Pose:
        pose = self.sample_many(np.array([time]))
        return Pose(pose.translations[0], pose.rotations[0], pose.scales[0])

    def sample_many(self, times) -> Pose:
        """Poses (N, J, ...) at N times: joints without tracks keep the rest pose."""
        if self.skeleton is None:
            raise ClipError("sampling a full pose needs a skeleton")
        times = np.asarray(times, dtype=float).reshape(-1)
        pose = self.skeleton.rest_pose(len(times))
        for channel, p in self._packs.items():
            getattr(pose, channel)[:, p["joints"]] = self.sample_channel(channel, times)
        self.skeleton.apply_mimic(pose)
        return pose

    def sample_into(self, time: float, pose: Pose) -> None:
        """Write the sample at time into pose's arrays (J, ...) in place."""
        for channel, p in self._packs.items():
            getattr(pose, channel)[p["joints"]] = self.sample_channel(channel, np.array([time]))[0]
        self.skeleton.apply_mimic(pose)


def sampler_for(clip: Clip, skeleton: Skeleton, cached: ClipSampler | None) -> ClipSampler:
    """Reuse cached unless the clip or skeleton changed since it was packed."""
    if (
        cached is not None
        and cached.clip is clip
        and cached.skeleton is skeleton
        and cached.version == clip.version
    ):
        return cached
    return ClipSampler(clip, skeleton)
