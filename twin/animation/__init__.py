"""Keyframe animation: skeletons and poses, clips and their sampling, playback."""

from twin.animation.clip import INTERPOLATIONS, Clip, ClipError, Interpolation, Track, ValueKind
from twin.animation.player import LOOP_MODES, AnimationPlayer, LoopMode, clip_time
from twin.animation.sampler import ClipSampler, sampler_for
from twin.animation.skeleton import JointType, Pose, Skeleton, SkeletonError

__all__ = [
    "INTERPOLATIONS",
    "LOOP_MODES",
    "AnimationPlayer",
    "Clip",
    "ClipError",
    "ClipSampler",
    "Interpolation",
    "JointType",
    "LoopMode",
    "Pose",
    "Skeleton",
    "SkeletonError",
    "Track",
    "ValueKind",
    "clip_time",
    "sampler_for",
]
