"""A clip's values against its joints' limits: the wrong unit and absurd numbers, caught.

A clip in radians that says degrees (or the other way round), a 10 m gripper, 35,000°:
drive would clamp them silently and render would draw a broken arm. The keyframes
suffice (no interpolation mode overshoots its neighbouring keys)."""

from __future__ import annotations

import math

import numpy as np

from twin.animation.clip import Clip, ValueKind
from twin.animation.units import format_value

TOLERANCE = 1e-6  # rad or m: a key written at the limit with rounding is at the limit


def _fmt(value: float, kind: str | None) -> str:
    return format_value(float(value), kind, ".4g", length_spec="g")


def clip_outside_limits(clip: Clip, limits: dict[str, tuple[float, float]]) -> list[str]:
    """One line per track with a key outside its joint's (lo, hi) (rad or m): the worst
    key, its time, the limits, and a hint where the numbers look like another unit."""
    problems = []
    for joint, track in clip.tracks.items():
        if track.values is None or joint not in limits:
            continue
        lo, hi = (float(x) for x in limits[joint])
        v = np.asarray(track.values, dtype=float)
        over = np.maximum(lo - v, v - hi)
        if not np.any(over > TOLERANCE):
            continue
        k = int(np.argmax(over))
        kind = track.value_kind
        field = ValueKind.ANGLE if kind == ValueKind.ANGLE else ValueKind.POSITION
        line = (
            f"tracks.{joint}.{field}: {_fmt(v[k], kind)} at {track.times[k]:g} s is outside "
            f"the joint's limits {_fmt(lo, kind)}..{_fmt(hi, kind)}"
        )
        if kind == ValueKind.ANGLE and np.abs(v).max() > 2 * math.pi:
            line += ' (more than a turn: degrees in a clip whose units.angle says "rad"?)'
        elif kind == ValueKind.POSITION and np.abs(v).max() > 1.0:
            line += " (more than a metre: millimetres where the clip needs metres?)"
        problems.append(line)
    return problems


__all__ = ["clip_outside_limits"]
