"""Mimic joints' own tracks, derived from their source joint's keys.

A mimic joint follows its source (value × multiplier + offset). Where interpolating
derived keys gives exactly the mimic of the interpolated source, the sampler samples the
mimic like any tracked joint and writes the final pose in one pass; elsewhere the
skeleton applies the mimic after sampling (Skeleton.apply_mimic)."""

from __future__ import annotations

import numpy as np

from twin.animation.clip import Interpolation, Track
from twin.animation.skeleton import JointType, Skeleton


def mimic_tracks(
    resolved: dict[str, Track], skeleton: Skeleton, interpolation: str
) -> tuple[dict[str, Track], bool]:
    """Tracks for mimic joints derived from their source's keys (value × multiplier +
    offset), where interpolating the derived keys gives exactly the mimic of the
    interpolated source: linear channels (prismatic), step, slerp about one axis (the
    angle moves linearly while consecutive keys are under 180° apart), and lerp mirrored
    (multiplier ±1). interpolation: the clip's, for tracks that name none. Returns the
    tracks and whether a mimic is left for sampling time (skeleton.apply_mimic), which
    is the fallback for everything else."""
    sk = skeleton
    out = dict(resolved)
    runtime = False
    sources = {s for s, _ in sk.mimic.values()}
    for dst, (src, mul) in sorted(sk.mimic.items()):
        kind_d, kind_s = sk.joint_types[dst], sk.joint_types[src]
        dst_name, src_name = sk.joint_names[dst], sk.joint_names[src]
        old = resolved.get(dst_name)
        movable = (JointType.REVOLUTE, JointType.PRISMATIC)
        if (
            kind_d not in movable
            or kind_s not in movable
            or src in sk.mimic
            or dst in sources
            or (old is not None and old.scales is not None)
        ):
            runtime = True
            continue
        offset = float(sk.mimic_offset.get(dst, 0.0))
        track = resolved.get(src_name)
        channel_s = "rotations" if kind_s == JointType.REVOLUTE else "translations"
        if track is None or getattr(track, channel_s) is None:
            if offset:
                runtime = True  # the mimic sits at its offset from a resting source
            else:
                out.pop(dst_name, None)  # source at rest: so is the mimic
            continue
        mode = track.interpolation or interpolation
        k = len(track.times)
        key_pose = sk.rest_pose(k)
        setattr(key_pose, channel_s, getattr(track, channel_s)[:, None].repeat(sk.joint_count, 1))
        values = sk._values_at(key_pose, np.array([src]))[:, 0]
        exact = mode == Interpolation.STEP
        if kind_s == JointType.REVOLUTE and mode != Interpolation.STEP:
            rebuilt = sk.rest_pose(k)
            sk._set_values_at(rebuilt, np.array([src]), values[:, None])
            q0, q1 = rebuilt.rotations[:, src], track.rotations
            twist_only = np.allclose(np.abs(np.sum(q0 * q1, axis=-1)), 1.0, atol=1e-12)
            steps = np.abs(np.diff(values))
            under_half_turn = bool(np.all(steps < np.pi - 1e-6))
            slerp_ok = mode == Interpolation.SLERP and under_half_turn
            if kind_d == JointType.REVOLUTE:
                slerp_ok = slerp_ok and bool(np.all(abs(mul) * steps < np.pi - 1e-6))
            mirrored = (
                mode == Interpolation.LERP and kind_d == JointType.REVOLUTE and abs(mul) == 1.0
            )
            exact = twist_only and (slerp_ok or mirrored)
        elif kind_s == JointType.PRISMATIC and mode != Interpolation.STEP:
            steps = np.abs(np.diff(values)) * abs(mul)
            exact = kind_d == JointType.PRISMATIC or (
                mode == Interpolation.SLERP and bool(np.all(steps < np.pi - 1e-6))
            )
        if not exact:
            runtime = True
            continue
        derived = sk.rest_pose(k)
        sk._set_values_at(derived, np.array([dst]), (values * mul + offset)[:, None])
        channel_d = "rotations" if kind_d == JointType.REVOLUTE else "translations"
        out[dst_name] = Track(
            track.times, interpolation=mode, **{channel_d: getattr(derived, channel_d)[:, dst]}
        )
    return out, runtime
