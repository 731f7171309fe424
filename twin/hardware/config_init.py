"""A joint map for a model (what `twin config init` writes).

One [[joints]] table per movable joint that mimics nothing, in chain order
(parents first, the file's order among siblings), in the format of
config/openmanipulator_x.toml: limits from the model (a continuous joint gets the
servo's one turn), velocity limits from the model's (URDF <limit velocity>) capped
by the servo's top speed, zero offset 2048, direction 1. A prismatic joint's servo
angle is its slide × ratio_deg_per_m; the file marks that ratio as an estimate
(a 15 mm pinion, as on ROBOTIS's gripper) until it is measured. The text is
validated as a config and against the model before it is written (atomically;
an existing file only with --force)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from twin.animation.skeleton import JointType
from twin.errors import ConfigError
from twin.hardware.config import POSITION_RANGE, parse_config
from twin.hardware.dxl import control_table as ct

if TYPE_CHECKING:
    from twin.assets.model import Model

#: Estimated servo radians per metre of a prismatic joint's slide: a 15 mm pinion
#: radius (ROBOTIS's OpenMANIPULATOR-X gripper library uses 0.015 m per radian).
ESTIMATED_RATIO_RAD_PER_M = 1.0 / 0.015
ZERO = 2048
TICKS = 4096
#: The servo-angle range at zero offset 2048, direction 1 (ticks 0..4095), degrees.
SERVO_LO_DEG = (POSITION_RANGE[0] - ZERO) * 360.0 / TICKS
SERVO_HI_DEG = (POSITION_RANGE[1] - ZERO) * 360.0 / TICKS
#: How far past the range a limit may lie and be clamped (one tick): ±π becomes the
#: servo's one turn instead of an error.
TICK_DEG = 360.0 / TICKS


def servo_top_speed_deg_s(servo: str) -> float:
    """No-load speed of the servo model at its nominal voltage, °/s (control table)."""
    try:
        return ct.model_spec(servo).motor.no_load_rpm * 6.0
    except ct.ControlTableError:
        raise ConfigError(
            f"--servo: unknown servo model {servo!r}; known: {', '.join(ct.MODELS)}"
        ) from None


def driven_joints(model: Model, only: list[str] | None = None) -> list[int]:
    """Skeleton indices of the joints a servo drives: moving, not mimics, chain order;
    only: just these of them (a ConfigError names any other)."""
    sk = model.skeleton
    driven = [
        k for k, kind in enumerate(sk.joint_types) if kind != JointType.FIXED and k not in sk.mimic
    ]
    if only is None:
        return driven
    names = [sk.joint_names[k] for k in driven]
    unknown = [n for n in only if n not in names]
    if unknown:
        raise ConfigError(
            f"--joints: {unknown[0]!r} is not a joint a servo can drive; the model's are "
            + ", ".join(names)
        )
    return [k for k in driven if sk.joint_names[k] in only]


def _fmt(x: float) -> str:
    text = f"{x:.6f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


def joint_map_text(
    model: Model,
    ids: list[int],
    *,
    servo: str = "XM430-W350",
    baud: int = 1_000_000,
    name: str | None = None,
    model_ref: str | None = None,
    joints: list[str] | None = None,
    packages: dict[str, str] | None = None,
) -> str:
    """The TOML text of a joint map for model (see the module notes)."""
    top = servo_top_speed_deg_s(servo)
    servo = ct.model_spec(servo).name
    rates = ct.model_spec(servo).baud_rates.values()
    if baud not in rates:
        raise ConfigError(
            f"--baud: the {servo} does not support {baud} baud; use one of "
            + ", ".join(str(b) for b in rates)
        )
    sk = model.skeleton
    driven = driven_joints(model, joints)
    names = [sk.joint_names[k] for k in driven]
    if not driven:
        raise ConfigError(f"{model.path}: the model has no joint a servo could drive")
    if len(ids) != len(driven):
        raise ConfigError(
            f"--ids: {len(ids)} id(s) for {len(driven)} joint(s); the model's driven joints, "
            f"in chain order: {', '.join(names)}"
        )
    lines = [
        f"# Joint map of {name or model.name}, written by `twin config init` from its model.",
        "#",
        "# Units: angles in degrees, angular velocity in degrees per second, acceleration in",
        "# degrees per second squared. Every limit is an angle of the servo horn relative to",
        "# its zero offset: for a revolute joint the joint angle, for a prismatic joint the",
        "# slide (metres) × ratio_deg_per_m. ticks = zero_offset_ticks + direction × angle ×",
        "# 4096 / 360; position control mode accepts 0..4095.",
        "#",
        "# Limits are the model's; velocity limits the model's, capped by the",
        f"# {servo}'s top speed ({top:.0f} °/s at no load). zero_offset_ticks = 2048 and",
        "# direction = 1 assume each servo is mounted with its zero at the model's rest pose",
        "# and turning with the joint axis: check on the arm and run `twin calibrate`.",
        "",
        f'name = "{name or model.name}"',
    ]
    if model_ref is not None:
        lines.append(f'model = "{model_ref}"    # relative to this file')
    if packages:
        lines += ["", "[package_paths]    # where the model's package:// URIs point"]
        lines += [f'{pkg} = "{folder}"' for pkg, folder in sorted(packages.items())]
    lines += [
        "",
        "[bus]",
        'port = "/dev/ttyUSB0"',
        f"baudrate = {baud}",
        "protocol = 2.0",
        "rate_hz = 100.0",
        "latency_timer_ms = 16.0",
        'on_exit = "torque_off"',
        "max_comm_failures = 5",
        "watchdog_s = 0.25",
        'realtime = "auto"',
    ]
    for k, sid in zip(driven, ids, strict=True):
        jname = sk.joint_names[k]
        kind = sk.joint_types[k]
        extras = model.joint_extras.get(jname, {})
        limits = model.joint_limits.get(jname)
        velocity = extras.get("velocity_limit")
        velocity = float(velocity) if velocity is not None and velocity > 0 else None
        block = ["", "[[joints]]", f'name = "{jname}"', f"servo_id = {sid}", f'model = "{servo}"']
        block += ["ticks_per_rev = 4096", f"zero_offset_ticks = {ZERO}", "direction = 1"]
        if kind == JointType.REVOLUTE:
            scale = 180.0 / math.pi
            if limits is None:
                lo, hi = SERVO_LO_DEG, SERVO_HI_DEG
                note = "no limits in the model (continuous): the servo's one turn"
            else:
                lo, hi = limits[0] * scale, limits[1] * scale
                note = f"the model's {_fmt(limits[0])}..{_fmt(limits[1])} rad"
        else:
            ratio = ESTIMATED_RATIO_RAD_PER_M * 180.0 / math.pi
            if limits is None:
                raise ConfigError(
                    f"{model.path}: joint {jname!r}: a prismatic joint needs limits in the model"
                )
            scale = ratio
            lo, hi = limits[0] * ratio, limits[1] * ratio
            note = f"the model's {_fmt(limits[0])}..{_fmt(limits[1])} m × ratio"
            block.append(
                f"ratio_deg_per_m = {_fmt(ratio)}    # ESTIMATE (a 15 mm pinion): measure the "
                "servo degrees per metre of slide and set it"
            )
        if lo < SERVO_LO_DEG - TICK_DEG - 1e-6 or hi > SERVO_HI_DEG + TICK_DEG + 1e-6:
            unit = "°" if kind == JointType.REVOLUTE else "° of servo angle"
            raise ConfigError(
                f"{model.path}: joint {jname!r}: limits {lo:.2f}..{hi:.2f}{unit} do not fit the "
                f"{servo}'s position range {SERVO_LO_DEG:.2f}..{SERVO_HI_DEG:.2f}° (ticks "
                f"{POSITION_RANGE[0]}..{POSITION_RANGE[1]} around zero offset {ZERO}); narrow "
                "the model's limits, or for a prismatic joint the ratio"
            )
        clamped = lo < SERVO_LO_DEG or hi > SERVO_HI_DEG
        lo, hi = max(lo, SERVO_LO_DEG), min(hi, SERVO_HI_DEG)
        if clamped:
            note += ", clamped to the servo's range"
        # the servo's ends exactly (179.912109375° is tick 4095), others to six decimals
        # rounded inwards: the file never allows more than the model
        lo_text = repr(lo) if lo == SERVO_LO_DEG else _fmt(math.ceil(lo * 1e6 - 1e-6) / 1e6)
        hi_text = repr(hi) if hi == SERVO_HI_DEG else _fmt(math.floor(hi * 1e6 + 1e-6) / 1e6)
        block.append(f"min_deg = {lo_text}    # {note}")
        block.append(f"max_deg = {hi_text}")
        if velocity is None:
            vel, vnote = top, f"the {servo}'s top speed (no velocity limit in the model)"
        elif velocity * scale > top:
            vel, vnote = top, f"the model's {_fmt(velocity)} capped at the servo's top speed"
        else:
            vel, vnote = velocity * scale, f"the model's {_fmt(velocity)}"
            vnote += " rad/s" if kind == JointType.REVOLUTE else " m/s × ratio"
        block.append(f"max_velocity_deg_s = {_fmt(vel)}    # {vnote}")
        block.append(
            f"max_acceleration_deg_s2 = {_fmt(5.0 * vel)}    # top speed in 0.2 s; 0 = no limit"
        )
        block += ["profile_velocity_deg_s = 0.0", "profile_acceleration_deg_s2 = 0.0"]
        lines += block
    return "\n".join(lines) + "\n"


def write_joint_map(
    model: Model, ids, out: Path, *, force: bool = False, package_paths=None, **options
) -> Path:
    """Write joint_map_text(model, ids, **options) to out, validated first. The model
    and package_paths ({NAME: folder}, written as [package_paths]) are named relative
    to out."""
    from twin.fileio import atomic_write_text
    from twin.hardware.drive.joint_map import JointMap

    out = Path(out)
    if out.exists() and not force:
        raise ConfigError(
            f"{out}: exists; pass --force to replace it (the old one is kept as .bak)"
        )
    if out.exists() and out.is_dir():
        raise ConfigError(f"{out}: is a folder; give the config file's name")
    ref = None
    if model.path is not None and Path(model.path).is_file():
        ref = _relative(Path(model.path).resolve(), out.resolve().parent)
    packages = {
        pkg: _relative(Path(folder).resolve(), out.resolve().parent)
        for pkg, folder in (package_paths or {}).items()
    }
    text = joint_map_text(model, ids, model_ref=ref, packages=packages, **options)
    config = parse_config(text, out)  # never write what we could not load
    JointMap(model.skeleton, config)
    atomic_write_text(out, text, backup=True)
    return out


def _relative(target: Path, start: Path) -> str:
    import os

    try:
        return Path(os.path.relpath(target, start)).as_posix()
    except ValueError:  # another drive
        return target.as_posix()
