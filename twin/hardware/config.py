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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.errors import ConfigError, ConfigFileError
from twin.hardware.drive.realtime import REALTIME
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl.control_table import ITEM
from twin.paths import data_path
from twin.recovery import save_or_recover

CONFIG_DIR = data_path("config")

# Ticks a servo accepts in position control mode (its position limits' range).
POSITION_RANGE = (ITEM["Min Position Limit"].lo, ITEM["Max Position Limit"].hi)
ON_EXIT = ("torque_off", "hold")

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


def default_config_path() -> Path:
    return CONFIG_DIR / "openmanipulator_x.toml"


@dataclass(frozen=True)
class JointConfig:
    name: str  # rig joint name
    servo_id: int
    model: str  # e.g. "XM430-W350"
    ticks_per_rev: int = 4096
    zero_offset_ticks: int = 2048  # ticks at joint value 0 (the rig's rest pose)
    direction: int = 1  # +1 or -1: servo turns with or against the joint axis
    min_rad: float = -math.pi  # servo-angle limits
    max_rad: float = math.pi
    max_velocity: float = math.radians(180.0)  # rad/s of the servo angle
    max_acceleration: float = math.radians(1000.0)  # rad/s²; 0 = unlimited
    profile_velocity: float = 0.0  # rad/s for the servo's own profile; 0 = off
    profile_acceleration: float = 0.0  # rad/s²; 0 = off
    ratio: float | None = None  # prismatic: servo rad per metre of slide

    @property
    def model_number(self) -> int:
        return ct.model_spec(self.model).model_number

    def ticks(self, angle: float) -> float:
        """Servo ticks (unrounded) for a servo angle in radians."""
        return self.zero_offset_ticks + self.direction * angle * self.ticks_per_rev / (2 * math.pi)


@dataclass(frozen=True)
class ArmConfig:
    path: Path | None
    joints: list[JointConfig]
    name: str = "arm"
    port: str = "/dev/ttyUSB0"
    baudrate: int = 1_000_000
    protocol: float = 2.0
    rate_hz: float = 100.0
    latency_timer_ms: float = 16.0  # the USB adapter's latency timer; sets reply timeouts
    on_exit: str = "torque_off"  # or "hold"
    max_comm_failures: int = 5  # consecutive failed cycles before the fault state
    watchdog_s: float = 0.25  # hold position when no fresh pose arrives for this long
    realtime: str = (
        "auto"  # the arm host's scheduling: auto, on, off (twin.hardware.drive.realtime)
    )
    model: Path | None = None  # the rig this map is for (the file's `model`); None: bundled
    # where the model's ROS packages live ([package_paths] NAME = "dir"), for package://
    package_paths: dict[str, Path] = field(default_factory=dict)
    arrays: JointArrays = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "arrays", JointArrays.of(self.joints))

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def servo_ids(self) -> list[int]:
        return [j.servo_id for j in self.joints]

    def joint(self, name: str) -> JointConfig:
        for j in self.joints:
            if j.name == name:
                return j
        raise ConfigError(f"{self.path}: no joint named {name!r} (joints: {self.joint_names})")

    def replace(self, **changes) -> ArmConfig:
        values = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "arrays"}
        values.update(changes)
        return ArmConfig(**values)

    def describe(self) -> str:
        where = str(self.path) if self.path else "<config>"
        return f"{self.name} ({where})"


@dataclass(frozen=True)
class JointArrays:
    """The joints' numbers as arrays (J,), for vectorised mapping and safety."""

    ids: np.ndarray
    ticks_per_rev: np.ndarray
    zero: np.ndarray
    direction: np.ndarray
    min_rad: np.ndarray
    max_rad: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    ticks_per_rad: np.ndarray  # signed: direction × ticks_per_rev / 2π
    tick_lo: np.ndarray  # integer tick limits (inside the angle limits), lo ≤ hi
    tick_hi: np.ndarray

    @staticmethod
    def of(joints: list[JointConfig]) -> JointArrays:
        def arr(attr, dtype=float):
            return np.array([getattr(j, attr) for j in joints], dtype=dtype)

        tpr = arr("ticks_per_rev")
        direction = arr("direction")
        zero = arr("zero_offset_ticks")
        ticks_per_rad = direction * tpr / (2 * np.pi)
        a = zero + ticks_per_rad * arr("min_rad")
        b = zero + ticks_per_rad * arr("max_rad")
        lo = np.ceil(np.minimum(a, b) - 1e-9)
        hi = np.floor(np.maximum(a, b) + 1e-9)
        return JointArrays(
            ids=arr("servo_id", int),
            ticks_per_rev=tpr,
            zero=zero,
            direction=direction,
            min_rad=arr("min_rad"),
            max_rad=arr("max_rad"),
            max_velocity=arr("max_velocity"),
            max_acceleration=arr("max_acceleration"),
            ticks_per_rad=ticks_per_rad,
            tick_lo=lo,
            tick_hi=hi,
        )

    def angles_to_ticks(self, angles: np.ndarray) -> np.ndarray:
        """Servo angles (rad) to unrounded ticks."""
        return self.zero + self.ticks_per_rad * angles

    def ticks_to_angles(self, ticks: np.ndarray) -> np.ndarray:
        return (np.asarray(ticks, dtype=float) - self.zero) / self.ticks_per_rad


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


def config_from_dict(doc: dict, path: Path | None = None) -> ArmConfig:
    def fail(key, problem):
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
    on_exit = b.get("on_exit", "torque_off")
    if on_exit not in ON_EXIT:
        fail("bus.on_exit", f"must be one of {', '.join(ON_EXIT)}, got {on_exit!r}")
    failures = b.get("max_comm_failures", 5)
    if not (1 <= failures <= 1000):
        fail("bus.max_comm_failures", f"must be 1..1000, got {failures}")
    watchdog = b.get("watchdog_s", 0.25)
    if not (0.0 < watchdog <= 60.0):
        fail("bus.watchdog_s", f"must be in (0, 60] seconds, got {watchdog}")
    realtime = b.get("realtime", "auto")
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
        on_exit=on_exit,
        max_comm_failures=failures,
        watchdog_s=watchdog,
        realtime=realtime,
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
    current = None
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
            lines[b[key]] = (
                f"{m.group(1)}{float(value)!r}  # narrowed by twin calibrate (was {m.group(2)})"
            )
            lines[b[key]] += line[len(body) :]
        if b["name"] not in offsets:
            continue
        value = int(offsets[b["name"]])
        if b["zero"] is not None:
            m = _ZERO.match(lines[b["zero"]].rstrip("\r\n"))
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
