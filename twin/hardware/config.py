"""Arm joint maps: which servo drives which rig joint, and how.

A config is a TOML file (see config/openmanipulator_x.toml, whose comments explain
every key). Angles are in degrees in the file and radians in code. Every limit is
an angle of the servo horn, so one set of arrays covers revolute joints (servo angle
= joint angle) and prismatic ones (servo angle = displacement × ratio).

load_config validates everything and names the file, the key and the problem;
save_zero_offsets rewrites only the zero offsets (and limits that a new zero narrows, see
limits_that_fit), keeping comments and a backup."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

from twin.errors import ConfigError, ConfigFileError
from twin.hardware.arm_config import POSITION_RANGE, ArmConfig, JointArrays, JointConfig, OnExit
from twin.hardware.config_validation import ON_EXIT, config_from_dict
from twin.paths import data_path
from twin.recovery import save_or_recover

__all__ = [
    "CONFIG_DIR",
    "ON_EXIT",
    "POSITION_RANGE",
    "ArmConfig",
    "JointArrays",
    "JointConfig",
    "OnExit",
    "config_from_dict",
    "default_config_path",
    "limits_that_fit",
    "load_config",
    "parse_config",
    "save_zero_offsets",
]

CONFIG_DIR = data_path("config")


def default_config_path() -> Path:
    return CONFIG_DIR / "openmanipulator_x.toml"


def load_config(path: str | Path | None = None) -> ArmConfig:
    """Read and validate a joint-map TOML file (default: the OpenMANIPULATOR-X)."""
    path = Path(path) if path is not None else default_config_path()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigFileError(path, None, "no such config file") from None
    except IsADirectoryError:
        raise ConfigFileError(path, None, "is a directory, not a config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigFileError(path, None, f"cannot read: {exc}") from None
    return parse_config(text, path)


def parse_config(text: str, path: str | Path | None = None) -> ArmConfig:
    path = Path(path) if path is not None else None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigFileError(path, None, f"not valid TOML ({exc})") from None
    return config_from_dict(doc, path)


_TABLE = re.compile(r"^\s*\[\[\s*joints\s*\]\]\s*(#.*)?$")
_OTHER_TABLE = re.compile(r"^\s*\[")
_ZERO = re.compile(r"^(\s*zero_offset_ticks\s*=\s*)(-?\d+)(.*)$")
_NAME = re.compile(r'^\s*name\s*=\s*"([^"]*)"')
_ID = re.compile(r"^\s*servo_id\s*=.*$")
_LIMIT = {
    "min_deg": re.compile(r"^(\s*min_deg\s*=\s*)([^#\s]+)(.*)$"),
    "max_deg": re.compile(r"^(\s*max_deg\s*=\s*)([^#\s]+)(.*)$"),
}


def limits_that_fit(joint: JointConfig, zero: int) -> tuple[float, float] | None:
    """The joint's limits (degrees) narrowed to what the servo's range 0..4095 leaves
    around a new zero offset, or None when they fit as they are. Narrowed ends lie on a
    whole tick, so the file says exactly what the servo can reach."""
    deg_per_tick = joint.direction * 360.0 / joint.ticks_per_rev  # exact for 4096 a turn
    lo, hi = math.degrees(joint.min_rad), math.degrees(joint.max_rad)
    # the angles at the ends of the servo's range, in the joint's sense
    a, b = sorted((t - zero) * deg_per_tick for t in POSITION_RANGE)
    if lo >= a - 1e-9 and hi <= b + 1e-9:
        return None
    return max(lo, a), min(hi, b)


def save_zero_offsets(
    config: ArmConfig,
    offsets: dict[str, int],
    limits: dict[str, tuple[float, float]] | None = None,
) -> tuple[Path, Path | None]:
    """Write new zero offsets (joint name -> ticks) into config's file, in place, and the
    new limits (joint name -> (min_deg, max_deg)) given in ``limits``.

    Only the zero_offset_ticks lines change (added after servo_id where missing), and the
    min_deg / max_deg lines of joints in ``limits`` (their comment says what they were), so
    the comments stay. The new text is validated before it is written; the old file is
    kept as <file>.bak. Returns (path, backup path)."""
    limits = limits or {}
    if config.path is None:
        raise ConfigError("this config was not read from a file; nothing to save to")
    path = Path(config.path)
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    blocks: list[dict] = []  # per [[joints]] table: name, line of zero, line of id
    current: dict | None = None
    for n, line in enumerate(lines):
        if _TABLE.match(line):
            current = {"name": None, "zero": None, "id": None, "min_deg": None, "max_deg": None}
            blocks.append(current)
            continue
        if _OTHER_TABLE.match(line):
            current = None
            continue
        if current is None:
            continue
        if (m := _NAME.match(line)) and current["name"] is None:
            current["name"] = m.group(1)
        elif _ZERO.match(line):
            current["zero"] = n
        elif _ID.match(line):
            current["id"] = n
        else:
            for key, pattern in _LIMIT.items():
                if pattern.match(line):
                    current[key] = n
    unknown = (set(offsets) | set(limits)) - {b["name"] for b in blocks}
    if unknown:
        raise ConfigFileError(
            path, "joints", f"no [[joints]] table for {', '.join(sorted(unknown))}"
        )
    inserts: dict[int, str] = {}
    for b in blocks:
        for key, value in zip(("min_deg", "max_deg"), limits.get(b["name"], ()), strict=False):
            if b[key] is None:
                raise ConfigFileError(path, f"joints ({b['name']})", f"has no {key} line")
            line = lines[b[key]]
            body = line.rstrip("\r\n")
            m = _LIMIT[key].match(body)
            assert m is not None, "the line matched this pattern when the block was read"
            lines[b[key]] = (
                f"{m.group(1)}{float(value)!r}  # narrowed by twin calibrate (was {m.group(2)})"
            )
            lines[b[key]] += line[len(body) :]
        if b["name"] not in offsets:
            continue
        value = int(offsets[b["name"]])
        if b["zero"] is not None:
            m = _ZERO.match(lines[b["zero"]].rstrip("\r\n"))
            assert m is not None, "the line matched _ZERO when the block was read"
            end = lines[b["zero"]][len(lines[b["zero"]].rstrip("\r\n")) :]
            lines[b["zero"]] = f"{m.group(1)}{value}{m.group(3)}{end}"
        elif b["id"] is not None:
            inserts[b["id"]] = f"zero_offset_ticks = {value}\n"
        else:
            raise ConfigFileError(path, f"joints ({b['name']})", "has no servo_id line to add to")
    for n in sorted(inserts, reverse=True):
        lines.insert(n + 1, inserts[n])
    new_text = "".join(lines)
    parse_config(new_text, path)  # never write a file we could not load
    # a failed save keeps the new offsets in a recovery file (twin.recovery) and says where
    save_or_recover(path, new_text, "the calibration", backup=True)
    backup = path.with_name(path.name + ".bak")
    return path, backup if backup.exists() else None
