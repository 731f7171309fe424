"""Where a clip puts the servos: target ticks at a clip time, for the drive cycle.

clip_targets chooses, once per clip and edit, between two ways to the same numbers:

- JointValueTargets, for clips keyed in joint values (twin clip files: an angle or a
  position per joint): one search of the key times, then per servo a straight line in
  ticks (zero offset + direction × ticks per radian × ratio × the interpolated value).
  It takes the place of the pose path only where that path, too, moves each value
  linearly between keys: step keys; prismatic joints; revolute slerp keys under 180°
  apart (slerp about one axis turns at a constant rate along the shorter arc) and inside
  ±180° (the joint map reads angles in [−180°, 180°)).
- PoseTargets, for every other clip (rotation keys from a model, lerp of rotations,
  keys a half turn apart): the ClipSampler's pose, mapped by JointMap.target_ticks.

Mimic joints need nothing here: no servo drives one (JointMap refuses it) and drive
samples with a mimic-free skeleton, so a mimic's track moves no servo on either path."""

from __future__ import annotations

from bisect import bisect_right

import numpy as np

from twin.animation.clip import Clip, Interpolation
from twin.animation.sampler import ClipSampler
from twin.animation.skeleton import JointType, Skeleton
from twin.hardware.drive.joint_map import JointMap

# revolute keys and steps must stay this far inside a half turn (as for exact mimic
# tracks): at exactly 180° slerp's arc and the angle read back are ambiguous
HALF_TURN = np.pi - 1e-6


class PoseTargets:
    """Any clip: sample the pose, map it to ticks."""

    def __init__(self, sampler: ClipSampler, joint_map: JointMap):
        self.clip = sampler.clip
        self.version = sampler.version
        self.skeleton = sampler.skeleton
        self.joint_map = joint_map
        self.sampler = sampler

    def ticks(self, at: float) -> np.ndarray:
        """Unrounded, unclamped target ticks (J,) at clip time `at`."""
        return self.joint_map.target_ticks(self.sampler.sample(at))


class JointValueTargets:
    """A joint-value clip as straight lines in ticks, one set per gap between key times.

    Gap g of the servo tracks' key times (searchsorted side='right', as the sampler
    looks up segments) holds per servo (t0, ticks at t0, ticks per second): before a
    track's first key it holds that key, after its last key the last, a step key holds
    until the next one."""

    def __init__(self, clip: Clip, version: int, skeleton: Skeleton, joint_map: JointMap,
                 times: list[float], rows: list[tuple]):  # fmt: skip
        self.clip = clip
        self.version = version
        self.skeleton = skeleton
        self.joint_map = joint_map
        self._times = times
        self._rows = rows

    @staticmethod
    def of(
        clip: Clip, version: int, skeleton: Skeleton, joint_map: JointMap
    ) -> JointValueTargets | None:
        """The clip's targets as lines, or None where they would not be exactly the pose
        path's (see the module docstring)."""
        a = joint_map.arrays
        zero = a.zero.tolist()
        per_unit = (a.ticks_per_rad * joint_map.ratio).tolist()  # ticks per rad or metre
        assert skeleton.joint_axes is not None, "Skeleton.__post_init__ fills in the axes"
        axis_length = np.linalg.norm(skeleton.joint_axes[joint_map.index], axis=-1)
        # per servo: (key times, key ticks, step) or None (at rest)
        lines: list[tuple[list[float], list[float], bool] | None] = []
        for j, name in enumerate(joint_map.names):
            track = clip.tracks.get(name)
            revolute = joint_map.types[j] == JointType.REVOLUTE
            if track is not None and track.values is None:
                if (track.rotations if revolute else track.translations) is not None:
                    return None  # keyed as a transform: the pose path reads it
                track = None  # scales only, say: the joint stays at rest
            if track is None:
                lines.append(None)
                continue
            values = track.values
            assert values is not None, "a track without values was skipped above"
            mode = track.interpolation or clip.interpolation
            steps = np.abs(np.diff(values))
            if revolute and (
                np.any(np.abs(values) >= HALF_TURN)
                or (mode == Interpolation.SLERP and np.any(steps >= HALF_TURN))
                or (mode == Interpolation.LERP and np.any(steps > 0))  # normalised lerp: not linear
            ):
                return None
            if not revolute and abs(axis_length[j] - 1.0) > 1e-12:
                return None  # the mapping reads a slide along the unit axis
            ticks = (zero[j] + per_unit[j] * values).tolist()
            lines.append((track.times.tolist(), ticks, mode == Interpolation.STEP))
        keyed = [line[0] for line in lines if line is not None]
        times = np.unique(np.concatenate(keyed)).tolist() if keyed else []
        rows = []
        for left in [-np.inf] + times:  # gap g starts at times[g - 1]
            row = []
            for j, line in enumerate(lines):
                if line is None:
                    row.append((0.0, zero[j], 0.0))
                    continue
                key_times, ticks, step = line
                i = bisect_right(key_times, left) - 1
                if i < 0:
                    row.append((0.0, ticks[0], 0.0))
                elif step or i == len(key_times) - 1:
                    row.append((0.0, ticks[i], 0.0))
                else:
                    slope = (ticks[i + 1] - ticks[i]) / (key_times[i + 1] - key_times[i])
                    row.append((key_times[i], ticks[i], slope))
            rows.append(tuple(row))
        return JointValueTargets(clip, version, skeleton, joint_map, times, rows)

    def ticks(self, at: float) -> list[float]:
        """Unrounded, unclamped target ticks (J,) at clip time `at`."""
        row = self._rows[bisect_right(self._times, at)]
        return [k0 + (at - t0) * slope for t0, k0, slope in row]


def clip_targets(
    clip: Clip,
    skeleton: Skeleton,
    joint_map: JointMap,
    cached: PoseTargets | JointValueTargets | None = None,
    joint_values: bool = True,
) -> PoseTargets | JointValueTargets:
    """The targets of clip for joint_map's servos, sampled with skeleton (drive's); cached
    is reused unless the clip was edited since. joint_values=False: always the pose path.

    Raises ClipError where sampling would (joints the model lacks, values of the wrong
    kind): the sampler is built either way, and it checks the clip."""
    if (
        cached is not None
        and cached.clip is clip
        and cached.version == clip.version
        and cached.skeleton is skeleton
        and cached.joint_map is joint_map
        and (joint_values or isinstance(cached, PoseTargets))
    ):
        return cached
    sampler = ClipSampler(clip, skeleton)
    if joint_values:
        direct = JointValueTargets.of(clip, sampler.version, skeleton, joint_map)
        if direct is not None:
            return direct
    return PoseTargets(sampler, joint_map)
