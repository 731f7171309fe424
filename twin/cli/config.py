"""`twin config init MODEL --ids 11,12,... --out FILE`: write a joint map for a model
(what it writes: twin.hardware.config_init)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twin.assets.packages import parse_package_paths
from twin.cli.args import add_package_path_argument, load_model_arg
from twin.cli.checks import baud_rate
from twin.errors import ConfigError
from twin.hardware.config_init import driven_joints, write_joint_map


def register(sub) -> None:
    config = sub.add_parser(
        "config",
        help="write arm joint maps",
        description="Arm joint maps (TOML): which servo drives which joint of a model.",
    )
    config_sub = config.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    init = config_sub.add_parser(
        "init",
        help="write a joint map for a model (URDF, xacro, glTF, ...): one servo per joint",
        description=(
            "Write a joint map for MODEL: one [[joints]] table per movable joint that mimics "
            "nothing, in chain order, with the given servo ids; limits from the model, "
            "velocity limits from the model capped by the servo's top speed, zero offset "
            "2048 and direction 1 (check them on the arm; `twin calibrate` sets the zero). "
            "A prismatic joint gets an estimated ratio, marked in the file. The config "
            "names the model, so `--config FILE` alone is enough for drive, mirror and view."
        ),
    )
    init.add_argument("model", metavar="MODEL", help="model file (.urdf, .xacro, .gltf, ...)")
    init.add_argument(
        "--ids", required=True, help="servo ids in chain order, e.g. 11,12,13,14,15 or 11-15"
    )
    init.add_argument(
        "--servo", default="XM430-W350", help="servo model of every joint (default XM430-W350)"
    )
    init.add_argument(
        "--baud", type=baud_rate(), default=1_000_000, help="bus baud rate (default 1000000)"
    )
    init.add_argument("--name", help="arm name (default: the model's)")
    init.add_argument(
        "--joints",
        metavar="NAME,...",
        help="only these joints get servos (default: every moving joint that mimics "
        "nothing, e.g. leave out fingers that a gripper servo moves through a linkage)",
    )
    init.add_argument("--out", type=Path, required=True, metavar="FILE", help="config to write")
    init.add_argument("--force", action="store_true", help="replace an existing file")
    add_package_path_argument(init)
    init.set_defaults(func=run_init)


def run_init(args: argparse.Namespace) -> int:
    model = load_model_arg(args.model, args)
    ids = parse_ids(args.ids)
    only = [n.strip() for n in args.joints.split(",") if n.strip()] if args.joints else None
    out = write_joint_map(
        model,
        ids,
        args.out,
        force=args.force,
        servo=args.servo,
        baud=args.baud,
        name=args.name,
        joints=only,
        package_paths=parse_package_paths(args.package_path),
    )
    joints = [model.skeleton.joint_names[k] for k in driven_joints(model, only)]
    pairs = ", ".join(f"{n}={i}" for n, i in zip(joints, ids, strict=True))
    print(f"wrote {out}: {len(joints)} joints ({pairs})", file=sys.stderr)
    return 0


def parse_ids(text: str) -> list[int]:
    """'11,12,13' or '11-15' → servo ids, each 0..252, no repeats."""
    ids: list[int] = []
    for part in filter(None, (p.strip() for p in str(text).split(","))):
        lo, sep, hi = part.partition("-")
        try:
            span = range(int(lo), int(hi) + 1) if sep else [int(part)]
        except ValueError:
            raise ConfigError(f"--ids: {part!r} is not an id or a range like 11-15") from None
        ids.extend(span)
    if not ids:
        raise ConfigError("--ids: give one servo id per joint, e.g. --ids 11,12,13")
    bad = [i for i in ids if not 0 <= i <= 252]
    if bad:
        raise ConfigError(f"--ids: servo ids are 0..252, got {bad[0]}")
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ConfigError(f"--ids: id {dup[0]} is given twice")
    return ids
