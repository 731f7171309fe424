"""Keyframe animation: skeletons and poses, clips and their sampling, playback."""

from twin.animation.clip import INTERPOLATIONS, Clip, ClipError, Track
from twin.animation.player import LOOP_MODES, AnimationPlayer, clip_time
from twin.animation.sampler import ClipSampler, sampler_for
from twin.animation.skeleton import Pose, Skeleton, SkeletonError

__all__ = [
    "INTERPOLATIONS",
    "LOOP_MODES",
    "AnimationPlayer",
    "Clip",
    "ClipError",
    "ClipSampler",
    "Pose",
    "Skeleton",
    "SkeletonError",
    "Track",
    "clip_time",
    "sampler_for",
]
