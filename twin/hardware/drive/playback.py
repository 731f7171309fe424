"""What drive plays (Source) and the goals it gives for a send time (Playback).

Playback samples the source at the time a sync write goes out (a clip by clock time, or a
pose under the watchdog), maps it to ticks (a joint-value clip goes straight to ticks:
twin.hardware.drive.targets) and limits it. It touches no bus: the controller
(twin.hardware.drive.controller) sends what it computes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from twin.animation.clip import Clip
from twin.animation.player import LoopMode, clip_time
from twin.animation.skeleton import Pose, Skeleton
from twin.errors import TwinError
from twin.hardware.config import ArmConfig
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.safety import GoalLimiter
from twin.hardware.drive.targets import JointValueTargets, PoseTargets, clip_targets

MAX_ASAP_DT = 0.05  # as-fast-as-possible mode: longest dt the limiter is given


@dataclass(frozen=True)
class Source:
    """What drive mode plays, published by the ECS adapter, play() or set_pose()."""

    wall: float  # clock time of publication
    clip: Clip | None = None
    playhead: float = 0.0
    speed: float = 1.0
    playing: bool = False
    loop: str = LoopMode.REPEAT
    pose: Pose | None = None
    expires: bool = True  # subject to the watchdog

    def time_at(self, t: float) -> float:
        assert self.clip is not None, "only a clip source has a clip time"
        head = self.playhead + (t - self.wall) * self.speed if self.playing else self.playhead
        return clip_time(head, self.clip.duration, self.loop)


class Playback:
    """Drive's goal computation for one arm: source (what plays), the rig it is mapped with
    (skeleton, joint_map), targets (the current clip's, cached per clip and edit) and
    last_send (clock time of the goals last sent, for the rate 0 step).

    joint_value_clips: interpolate joint-value clips straight to ticks where that gives
    the pose path's numbers; False samples every clip's pose (the reference the direct
    path is tested and benchmarked against)."""

    def __init__(
        self, config: ArmConfig, limiter: GoalLimiter, rate_hz: float, joint_value_clips: bool
    ):
        self.config = config
        self.limiter = limiter
        self.rate_hz = rate_hz
        self.joint_value_clips = joint_value_clips
        self.source: Source | None = None
        self.skeleton: Skeleton | None = None
        self.joint_map: JointMap | None = None
        self.targets: PoseTargets | JointValueTargets | None = None
        self.last_send: float | None = None
        self._drive_skeleton: Skeleton | None = None

    def bind(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        self.joint_map = JointMap(skeleton, self.config)
        # Drive samples clips with a mimic-free twin of the skeleton: servos never drive
        # mimic joints, and updating them is most of a sample's cost.
        self._drive_skeleton = replace(skeleton, mimic={}) if skeleton.mimic else skeleton
        self.targets = None

    def check_clip(self, clip: Clip) -> None:
        """Raise if the rig cannot play clip (other joints): here, not as a silent hold in
        every cycle. Nothing to check before a skeleton is bound."""
        if self._drive_skeleton is not None:
            self.targets = self._clip_targets(clip)

    def goals(self, t_send: float, dt: float) -> tuple[np.ndarray, float | None, bool]:
        """(goals, clip time they were sampled at or None, whether the source is fresh) for
        a send at t_send; a lost source (the watchdog) or a clip being edited holds."""
        src = self.source
        if src is None or (src.expires and t_send - src.wall > self.config.watchdog_s):
            return self.limiter.hold(dt), None, False
        at = None
        try:
            if src.clip is not None:
                self.targets = targets = self._clip_targets(src.clip)
                at = src.time_at(t_send)
                target = targets.ticks(at)
            else:
                assert self.joint_map is not None, "a source plays only once a rig is bound"
                assert src.pose is not None, "a source without a clip carries a pose"
                target = self.joint_map.target_ticks(src.pose)
        except (TwinError, RuntimeError, ValueError, IndexError, KeyError):
            return self.limiter.hold(dt), None, True  # the clip was being edited: hold
        return self.limiter.step(target, dt), at, True

    def dt(self, now: float) -> float:
        """The limiter's step for a send at now: one period, or at rate 0 the time since
        the last send (bounded)."""
        if self.rate_hz > 0:
            return 1.0 / self.rate_hz
        if self.last_send is None:
            return 1e-3
        return min(max(now - self.last_send, 1e-4), MAX_ASAP_DT)

    def _clip_targets(self, clip: Clip) -> PoseTargets | JointValueTargets:
        assert self._drive_skeleton is not None and self.joint_map is not None, "bind first"
        return clip_targets(
            clip, self._drive_skeleton, self.joint_map, self.targets, self.joint_value_clips
        )
