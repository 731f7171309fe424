"""`twin clip ...`: inspect clip files."""

from __future__ import annotations

import argparse
import math

import numpy as np

from twin.animation.clip import ValueKind
from twin.animation.clipfile import default_clip_path, load_clip


def register(sub) -> None:
    clip = sub.add_parser(
        "clip",
        help="inspect animation clips",
        description="Inspect keyframe clips (JSON files in config/clips/).",
    )
    clip_sub = clip.add_subparsers(dest="clip_command", metavar="ACTION", required=True)
    show = clip_sub.add_parser(
        "show",
        help="print a clip's joints, keyframes, duration and interpolation",
        description="Print a clip's joints, keyframe times and values (degrees / metres), "
        "duration and interpolation.",
    )
    show.add_argument(
        "file", nargs="?", default=None, help=f"clip file (default: {default_clip_path().name})"
    )
    show.set_defaults(func=run_show)


def _fmt_values(track) -> str:
    if track.values is not None:
        if track.value_kind == ValueKind.ANGLE:
            return "angle°  " + " ".join(f"{math.degrees(v):7.2f}" for v in track.values)
        return "pos m   " + " ".join(f"{v:7.4f}" for v in track.values)
    parts = []
    if track.rotations is not None:
        angles = 2 * np.degrees(np.arccos(np.clip(np.abs(track.rotations[:, 3]), 0, 1)))
        parts.append("rot°    " + " ".join(f"{a:7.2f}" for a in angles))
    if track.translations is not None:
        parts.append("transl. " + " ".join(f"({','.join(f'{x:.3f}' for x in t)})"
                                           for t in track.translations))  # fmt: skip
    if track.scales is not None:
        parts.append("scale")
    return "; ".join(parts)


def run_show(args: argparse.Namespace) -> int:
    path = args.file or default_clip_path()
    clip = load_clip(path)
    keys = clip.keyframe_times()
    print(f"clip        {clip.name}  ({path})")
    print(f"duration    {clip.duration:.3f} s")
    print(f"interpolate {clip.interpolation}")
    print(f"keyframes   {len(keys)} at " + ", ".join(f"{t:g}" for t in keys) + " s")
    print(f"joints      {len(clip.tracks)}")
    width = max(len(j) for j in clip.tracks)
    for joint, track in clip.tracks.items():
        interp = track.interpolation or clip.interpolation
        print(f"  {joint:<{width}}  {len(track.times):2d} keys  {interp:<5}  {_fmt_values(track)}")
    return 0
