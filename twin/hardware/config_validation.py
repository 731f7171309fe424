"""A joint-map document (parsed TOML) checked key by key into an ArmConfig.

Every problem raises ConfigFileError naming the file, the key and the problem; ints
are accepted where a number is wanted, and nothing unknown passes silently."""

from __future__ import annotations

import math
from pathlib import Path
from typing import NoReturn

from twin.errors import ConfigFileError
from twin.hardware.arm_config import POSITION_RANGE, ArmConfig, JointConfig, OnExit
from twin.hardware.dxl import control_table as ct
from twin.hardware.realtime import REALTIME, Realtime

ON_EXIT = tuple(e.value for e in OnExit)

_BUS_KEYS = {
    "port": str,
    "baudrate": int,
    "protocol": float,
    "rate_hz": float,
    "latency_timer_ms": float,
    "on_exit": str,
    "max_comm_failures": int,
    "watchdog_s": float,
    "realtime": str,
}
_JOINT_KEYS = {
    "name": str,
    "servo_id": int,
    "model": str,
    "ticks_per_rev": int,
    "zero_offset_ticks": int,
    "direction": int,
    "min_deg": float,
    "max_deg": float,
    "max_velocity_deg_s": float,
    "max_acceleration_deg_s2": float,
    "profile_velocity_deg_s": float,
    "profile_acceleration_deg_s2": float,
    "ratio_deg_per_m": float,
}
_JOINT_REQUIRED = ("name", "servo_id", "model", "min_deg", "max_deg", "max_velocity_deg_s")


def config_from_dict(doc: dict, path: Path | None = None) -> ArmConfig:
    def fail(key: str | None, problem: str) -> NoReturn:
        raise ConfigFileError(path, key, problem)

    unknown = set(doc) - {"name", "model", "package_paths", "bus", "joints"}
    if unknown:
        fail(None, f"unknown top-level key(s) {', '.join(sorted(unknown))}; "
             "expected name, model, [package_paths], [bus] and [[joints]]")  # fmt: skip
    name = doc.get("name", path.stem if path else "arm")
    if not isinstance(name, str):
        fail("name", "must be a string")
    model_path = None
    if "model" in doc:
        ref = doc["model"]
        if not isinstance(ref, str) or not ref.strip():
            fail("model", "must be the path of the arm's model file, relative to this file")
        model_path = Path(ref).expanduser()
        if not model_path.is_absolute():
            model_path = (path.parent if path is not None else Path.cwd()) / model_path
        if not model_path.is_file():
            fail("model", f"no such model file {model_path}")
    package_paths: dict[str, Path] = {}
    packages = doc.get("package_paths", {})
    if not isinstance(packages, dict):
        fail("package_paths", 'must be a table: [package_paths] NAME = "folder"')
    for pkg, folder in packages.items():
        if not isinstance(folder, str) or not folder.strip():
            fail(f"package_paths.{pkg}", "must be the package's folder, relative to this file")
        where = Path(folder).expanduser()
        if not where.is_absolute():
            where = (path.parent if path is not None else Path.cwd()) / where
        if not where.is_dir():
            fail(f"package_paths.{pkg}", f"no such folder {where}")
        package_paths[pkg] = where
    bus = doc.get("bus", {})
    if not isinstance(bus, dict):
        fail("bus", "must be a table: [bus]")
    b = _typed(bus, _BUS_KEYS, "bus", fail)
    baudrate = b.get("baudrate", 1_000_000)
    if baudrate not in ct.BAUD_RATES:
        fail("bus.baudrate", f"{baudrate} is not a DYNAMIXEL baud rate; use one of "
             f"{', '.join(str(r) for r in ct.BAUD_RATES)}")  # fmt: skip
    protocol = b.get("protocol", 2.0)
    if protocol != 2.0:
        fail("bus.protocol", f"only Protocol 2.0 is supported, got {protocol}")
    rate = b.get("rate_hz", 100.0)
    if not (0.0 < rate <= 5000.0):
        fail("bus.rate_hz", f"must be in (0, 5000] cycles per second, got {rate}")
    latency = b.get("latency_timer_ms", 16.0)
    if not (0.0 <= latency <= 255.0):
        fail("bus.latency_timer_ms", f"must be 0..255 ms, got {latency}")
    on_exit = b.get("on_exit", OnExit.TORQUE_OFF)
    if on_exit not in ON_EXIT:
        fail("bus.on_exit", f"must be one of {', '.join(ON_EXIT)}, got {on_exit!r}")
    failures = b.get("max_comm_failures", 5)
    if not (1 <= failures <= 1000):
        fail("bus.max_comm_failures", f"must be 1..1000, got {failures}")
    watchdog = b.get("watchdog_s", 0.25)
    if not (0.0 < watchdog <= 60.0):
        fail("bus.watchdog_s", f"must be in (0, 60] seconds, got {watchdog}")
    realtime = b.get("realtime", Realtime.AUTO)
    if realtime not in REALTIME:
        fail("bus.realtime", f"must be one of {', '.join(REALTIME)}, got {realtime!r}")
    port = b.get("port", "/dev/ttyUSB0")
    if not port:
        fail("bus.port", "must name a serial device, e.g. /dev/ttyUSB0")

    joints_doc = doc.get("joints")
    if not isinstance(joints_doc, list) or not joints_doc:
        fail("joints", "needs at least one [[joints]] table")
    joints = []
    seen_names: dict[str, int] = {}
    seen_ids: dict[int, int] = {}
    for i, jd in enumerate(joints_doc):
        key = f"joints[{i}]"
        if not isinstance(jd, dict):
            fail(key, "must be a table: [[joints]]")
        j = _typed(jd, _JOINT_KEYS, key, fail)
        for req in _JOINT_REQUIRED:
            if req not in j:
                fail(f"{key}.{req}", "is missing")
        jname = j["name"]
        key = f"joints[{i}] ({jname})"
        if jname in seen_names:
            fail(
                f"{key}.name", f"joint {jname!r} is listed twice (also joints[{seen_names[jname]}])"
            )
        seen_names[jname] = i
        sid = j["servo_id"]
        if not (0 <= sid <= 252):
            fail(f"{key}.servo_id", f"must be 0..252, got {sid}")
        if sid in seen_ids:
            fail(f"{key}.servo_id", f"duplicate servo id {sid} (also joints[{seen_ids[sid]}])")
        seen_ids[sid] = i
        model = j["model"]
        if model not in ct.MODELS:
            fail(f"{key}.model", f"unknown servo model {model!r}; known: {', '.join(ct.MODELS)}")
        rates = ct.MODELS[model].baud_rates.values()
        if baudrate not in rates:
            fail("bus.baudrate", f"{model} ({key}) does not support {baudrate} baud; it "
                 f"supports {', '.join(map(str, rates))}")  # fmt: skip
        tpr = j.get("ticks_per_rev", 4096)
        if tpr != 4096:
            fail(f"{key}.ticks_per_rev", f"X-series servos have 4096 ticks a turn, got {tpr}")
        zero = j.get("zero_offset_ticks", 2048)
        if not (POSITION_RANGE[0] <= zero <= POSITION_RANGE[1]):
            fail(f"{key}.zero_offset_ticks", f"must be within the servo's range "
                 f"{POSITION_RANGE[0]}..{POSITION_RANGE[1]}, got {zero}")  # fmt: skip
        direction = j.get("direction", 1)
        if direction not in (1, -1):
            fail(f"{key}.direction", f"must be 1 or -1, got {direction}")
        lo, hi = j["min_deg"], j["max_deg"]
        if not lo < hi:
            fail(f"{key}.min_deg", f"min_deg ({lo}) must be below max_deg ({hi})")
        vel = j["max_velocity_deg_s"]
        if not vel > 0:
            fail(f"{key}.max_velocity_deg_s", f"must be > 0, got {vel}")
        acc = j.get("max_acceleration_deg_s2", 0.0)
        if acc < 0:
            fail(f"{key}.max_acceleration_deg_s2", f"must be ≥ 0 (0 = unlimited), got {acc}")
        pv = j.get("profile_velocity_deg_s", 0.0)
        pa = j.get("profile_acceleration_deg_s2", 0.0)
        if pv < 0:
            fail(f"{key}.profile_velocity_deg_s", f"must be ≥ 0 (0 = off), got {pv}")
        if pa < 0:
            fail(f"{key}.profile_acceleration_deg_s2", f"must be ≥ 0 (0 = off), got {pa}")
        ratio = j.get("ratio_deg_per_m")
        if ratio is not None and ratio == 0:
            fail(f"{key}.ratio_deg_per_m", "must not be 0")
        jc = JointConfig(
            name=jname,
            servo_id=sid,
            model=model,
            ticks_per_rev=tpr,
            zero_offset_ticks=zero,
            direction=direction,
            min_rad=math.radians(lo),
            max_rad=math.radians(hi),
            max_velocity=math.radians(vel),
            max_acceleration=math.radians(acc),
            profile_velocity=math.radians(pv),
            profile_acceleration=math.radians(pa),
            ratio=math.radians(ratio) if ratio is not None else None,
        )
        t_lo, t_hi = sorted((jc.ticks(jc.min_rad), jc.ticks(jc.max_rad)))
        if t_lo < POSITION_RANGE[0] - 1e-6 or t_hi > POSITION_RANGE[1] + 1e-6:
            fail(f"{key}.min_deg", f"limits {lo}..{hi}° with zero offset {zero} and direction "
                 f"{direction} span ticks {t_lo:.0f}..{t_hi:.0f}, outside the servo's range "
                 f"{POSITION_RANGE[0]}..{POSITION_RANGE[1]}")  # fmt: skip
        if math.ceil(t_lo - 1e-9) > math.floor(t_hi + 1e-9):
            fail(f"{key}.min_deg", f"limits {lo}..{hi}° span ticks {t_lo:.2f}..{t_hi:.2f}, "
                 "which contain no whole tick: every goal would lie outside them")  # fmt: skip
        joints.append(jc)
    return ArmConfig(
        path=path,
        joints=joints,
        name=name,
        port=port,
        baudrate=baudrate,
        protocol=protocol,
        rate_hz=rate,
        latency_timer_ms=latency,
        on_exit=OnExit(on_exit),
        max_comm_failures=failures,
        watchdog_s=watchdog,
        realtime=Realtime(realtime),
        model=model_path,
        package_paths=package_paths,
    )


def _typed(table: dict, schema: dict, where: str, fail) -> dict:
    """The table's values checked against schema (int accepted where float is wanted)."""
    out = {}
    for key, value in table.items():
        if key not in schema:
            fail(f"{where}.{key}", f"unknown key; allowed: {', '.join(sorted(schema))}")
        want = schema[key]
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or isinstance(value, bool):
            kind = {int: "an integer", float: "a number", str: "a string"}[want]
            fail(f"{where}.{key}", f"must be {kind}, got {value!r}")
        if want is float and not math.isfinite(value):
            fail(f"{where}.{key}", "must be a finite number")
        out[key] = value
    return out
