"""ClipSampler: a clip packed, bound to a skeleton, for vectorised sampling.

It packs all tracks of a clip into flat arrays so that sampling every joint, or many
instances at different times, is a handful of numpy calls with no per-joint loop.
sampler_for keeps one packed until its clip or skeleton changes."""

from __future__ import annotations

from typing import Any

import numpy as np

from twin.animation.clip import (
    CHANNEL_WIDTH,
    CHANNELS,
    INTERPOLATIONS,
    Clip,
    ClipError,
    clip_mismatch,
)
from twin.animation.mimic_tracks import mimic_tracks
from twin.animation.skeleton import Pose, Skeleton

# most table entries (gaps × tracks × columns) a timeline's by-gap table may hold
_GAP_TABLE_LIMIT = 1 << 20


class ClipSampler:
    """A clip packed for vectorised sampling, bound to a skeleton's joint order.

    Per channel, the keys of all tracks are concatenated and, per key, everything
    about the segment that starts there and does not depend on the time (the next
    value, 1 / duration, the slerp arc) is one row of a table. Channels keyed at the
    same times share a timeline: the union of its tracks' key times with a lookup
    table from each gap of the union to every track's segment, so one searchsorted
    of the N times (not N × tracks) and one gather of table rows locate everything.
    Where it fits (_GAP_TABLE_LIMIT) the lookup is done ahead: every track's row per
    gap, so one gather by gap does it. Tables are kept column by column, so that each
    column of the gathered rows is one contiguous (N, T) array: numpy's cost per
    element on the strided columns of (N, T, width) arrays is several times that.
    Channels whose tracks hold one value throughout are written, not sampled.
    Mimic joints get their own derived tracks where that is exact (see mimic_tracks),
    so sampling writes the final pose without a second pass."""

    def __init__(self, clip: Clip, skeleton: Skeleton | None):
        self.clip = clip
        self.skeleton = skeleton
        self.version = clip.version
        names = list(clip.tracks)
        if skeleton is not None:
            missing = [n for n in names if n not in skeleton.joint_names]
            if missing:
                raise ClipError(clip_mismatch(clip, skeleton, missing))
        resolved = {}
        for n, t in clip.tracks.items():
            if t.values is not None and skeleton is None:
                raise ClipError(f"track {n!r} holds joint values: sampling it needs a skeleton")
            resolved[n] = t.resolved(skeleton, n) if skeleton is not None else t
        self._runtime_mimic = False
        if skeleton is not None and skeleton.mimic:
            resolved, self._runtime_mimic = mimic_tracks(resolved, skeleton, clip.interpolation)
        self._packs = {}
        for channel in CHANNELS:
            tracks = [(n, t) for n, t in resolved.items() if getattr(t, channel) is not None]
            if tracks:
                self._packs[channel] = self._pack(channel, tracks)
        joint_count = skeleton.joint_count if skeleton is not None else -1
        for p in self._packs.values():  # tracks of every joint in order: no scatter
            p["whole"] = bool(
                len(p["joints"]) == joint_count
                and np.array_equal(p["joints"], np.arange(joint_count))
            )
        # channels keyed at the same times on the same tracks (translation and rotation
        # of one keyframe, say) share one timeline
        self._lines: list[dict] = []
        for channel, p in self._packs.items():
            if p["constant"] is not None:
                continue
            for line in self._lines:
                q = self._packs[line["channels"][0]]
                if all(np.array_equal(p[k], q[k]) for k in ("times", "start", "end", "inv_dt")):
                    line["channels"].append(channel)
                    break
            else:
                self._lines.append({"channels": [channel]})
        for line in self._lines:
            self._build_line(line)
        self._constants = [c for c, p in self._packs.items() if p["constant"] is not None]
        # rest scales of 1 that no track changes: local matrices need no scale pass
        self.unit_scales = (
            skeleton is not None
            and "scales" not in self._packs
            and bool(np.all(skeleton.rest_scales == 1.0))
        )

    def _pack(self, channel: str, tracks):
        starts, ends, times, value_parts, modes = [], [], [], [], []
        offset = 0
        for _, t in tracks:
            k = len(t.times)
            starts.append(offset)
            ends.append(offset + k - 1)
            times.append(t.times)
            value_parts.append(getattr(t, channel))
            modes.append(INTERPOLATIONS.index(t.interpolation or self.clip.interpolation))
            offset += k
        start, end = np.array(starts), np.array(ends)
        all_times = np.concatenate(times)
        values = np.concatenate(value_parts)
        # Per key i, everything about the segment i → i+1 that does not depend on t:
        # 1 / duration, the next key's value (sign-aligned for rotations), and for
        # slerp the arc angle θ and 1 / sin θ. A track's last key is a segment of
        # length zero onto itself.
        last = np.zeros(len(all_times), dtype=bool)
        last[end] = True
        nxt = np.where(last, np.arange(len(all_times)), np.arange(len(all_times)) + 1)
        seg = all_times[nxt] - all_times
        inv_dt = np.where(seg > 0, 1.0 / np.where(seg > 0, seg, 1.0), 0.0)
        mode = np.repeat(modes, end - start + 1)
        inv_dt[mode == 2] = 0.0  # step holds the earlier key
        v1 = values[nxt]
        pack: dict[str, Any] = {
            "start": start,
            "end": end,
            "times": all_times,
            "inv_dt": inv_dt,
            "track_times": times,
            "joints": (
                self.skeleton.indices([n for n, _ in tracks])
                if self.skeleton is not None
                else np.arange(len(tracks))
            ),
        }
        if channel == "rotations":
            dot = np.sum(values * v1, axis=-1)
            v1 = np.where(dot[:, None] < 0, -v1, v1)
            theta = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
            # Slerp is cos(uθ)·v0 + sin(uθ)·p with p = (v1 - cos θ·v0) / sin θ, the unit
            # quaternion orthogonal to v0 in their plane (the usual weights
            # sin((1-u)θ)/sin θ and sin(uθ)/sin θ, regrouped). It stays accurate for tiny
            # θ in float64; θ is floored at 1e-6 so equal keys (and a track's last key)
            # give v0. lerp tracks keep v1 in p's place, interpolate linearly and
            # normalise.
            linear = mode == 1
            theta = np.where(linear, 0.0, np.maximum(theta, 1e-6))
            inv_sin = np.where(linear, 0.0, 1.0 / np.where(linear, 1.0, np.sin(theta)))
            cot = np.cos(theta) * inv_sin
            perp = np.where(linear[:, None], v1, inv_sin[:, None] * v1 - cot[:, None] * values)
            pack["columns"] = [values, perp, theta[:, None]]
            pack["linear"] = bool(linear.any())
            if pack["linear"]:
                pack["columns"].append(linear[:, None].astype(float))
        else:
            pack["columns"] = [values, v1 - values]
        # every track holds one value throughout (baked translations, say): no search
        pack["constant"] = values[start] if np.array_equal(values, v1) else None
        return pack

    def _build_line(self, line: dict) -> None:
        """One timeline: union of key times, lookup table, and the rows of every
        channel on it (key time, 1 / duration, then each channel's columns)."""
        first = self._packs[line["channels"][0]]
        union = np.unique(np.concatenate(first["track_times"]))
        # gap g of the union (searchsorted side='right') → each track's segment key
        lut = np.empty((len(union) + 1, len(first["start"])), dtype=np.intp)
        before = np.concatenate([[-np.inf], union])
        for k, times in enumerate(first["track_times"]):
            seg = np.searchsorted(times, before, side="right") - 1
            lut[:, k] = first["start"][k] + np.clip(seg, 0, len(times) - 1)
        columns = [first["times"][:, None], first["inv_dt"][:, None]]
        offsets = {}
        width = 2
        for channel in line["channels"]:
            offsets[channel] = width
            for c in self._packs[channel]["columns"]:
                columns.append(c)
                width += c.shape[1]
        table = np.concatenate(columns, axis=1).T  # (width, keys)
        line["union"] = union
        line["offsets"] = offsets
        if lut.size * width <= _GAP_TABLE_LIMIT:
            line["gaps"] = np.ascontiguousarray(table[:, lut])  # (width, gaps, T)
        else:
            line["gaps"] = None
            line["lut"] = lut
            line["table"] = np.ascontiguousarray(table)

    def _line_rows(self, line: dict, times: np.ndarray):
        """Every track's segment row at the N times as columns (width, N, T), and u (N, T)."""
        gap = np.searchsorted(line["union"], times, side="right")
        if line["gaps"] is not None:
            rows = np.take(line["gaps"], gap, axis=1)
        else:
            rows = np.take(line["table"], np.take(line["lut"], gap, axis=0), axis=1)
        u = np.subtract(times[:, None], rows[0])
        u *= rows[1]
        np.clip(u, 0.0, 1.0, out=u)  # before a track's first key: hold it
        return rows, u

    def _interpolate(self, channel: str, line, rows, u, out) -> None:
        """Values of channel at the rows' times, written into out (N, T, width)."""
        c = line["offsets"][channel]
        target = out.transpose(2, 0, 1)  # (width, N, T), as the rows' columns
        if channel != "rotations":
            value = np.multiply(rows[c + 3 : c + 6], u)
            np.add(value, rows[c : c + 3], out=target)
            return
        # θ ≤ π/2 (the shorter arc), so cos(uθ) = √(1 - sin²(uθ)): one sine (and
        # |sin| ≤ 1 keeps 1 - sin² ≥ 0 in floating point)
        sine = np.multiply(u, rows[c + 8])
        np.sin(sine, out=sine)
        cosine = np.multiply(sine, sine)
        np.subtract(1.0, cosine, out=cosine)
        np.sqrt(cosine, out=cosine)
        lerp = self._packs[channel]["linear"]
        if lerp:
            linear = rows[c + 9] != 0.0
            np.copyto(cosine, 1.0 - u, where=linear)
            np.copyto(sine, u, where=linear)
        np.add(
            np.multiply(rows[c : c + 4], cosine), np.multiply(rows[c + 4 : c + 8], sine), out=target
        )
        if lerp:
            out /= np.sqrt(np.sum(out * out, axis=-1, keepdims=True))

    def _sample(self, times: np.ndarray, pose: Pose) -> None:
        """Every packed channel at times into pose (N, J, ...), in place."""
        for channel in self._constants:
            p = self._packs[channel]
            target = getattr(pose, channel)
            if p["whole"]:
                target[...] = p["constant"]
            else:
                target[:, p["joints"]] = p["constant"]
        for line in self._lines:
            rows, u = self._line_rows(line, times)
            for channel in line["channels"]:
                target = getattr(pose, channel)
                p = self._packs[channel]
                if p["whole"]:
                    self._interpolate(channel, line, rows, u, target)
                else:
                    values = np.empty((len(times), len(p["joints"]), CHANNEL_WIDTH[channel]))
                    self._interpolate(channel, line, rows, u, values)
                    target[:, p["joints"]] = values
        if self._runtime_mimic:
            assert self.skeleton is not None  # runtime mimic comes from the skeleton
            self.skeleton.apply_mimic(pose)

    def sample_channel(self, channel: str, times: np.ndarray) -> np.ndarray:
        """Values (N, T, width) of one channel's T tracks at N times."""
        times = np.asarray(times, dtype=float).reshape(-1)
        p = self._packs[channel]
        if p["constant"] is not None:
            return np.broadcast_to(p["constant"], (len(times),) + p["constant"].shape).copy()
        line = next(ln for ln in self._lines if channel in ln["channels"])
        out = np.empty((len(times), len(p["joints"]), CHANNEL_WIDTH[channel]))
        rows, u = self._line_rows(line, times)
        self._interpolate(channel, line, rows, u, out)
        return out

    def sample(self, time: float) -> Pose:
        pose = self.sample_many(np.array([time]))
        return Pose(pose.translations[0], pose.rotations[0], pose.scales[0])

    def sample_many(self, times, out: Pose | None = None) -> Pose:
        """Poses (N, J, ...) at N times: joints without tracks keep the rest pose.

        out: a Pose (N, J, ...) to write into (its untracked joints are left as they
        are, so one made by skeleton.rest_pose(N) stays valid frame after frame)."""
        if self.skeleton is None:
            raise ClipError("sampling a full pose needs a skeleton")
        times = np.asarray(times, dtype=float).reshape(-1)
        pose = self.skeleton.rest_pose(len(times)) if out is None else out
        self._sample(times, pose)
        return pose

    def sample_into(self, time: float, pose: Pose) -> None:
        """Write the sample at time into pose's arrays (J, ...) in place."""
        batch = Pose(pose.translations[None], pose.rotations[None], pose.scales[None])
        self._sample(np.array([float(time)]), batch)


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
