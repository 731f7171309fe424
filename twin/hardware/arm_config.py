"""The arm's joint map as data: which servo drives which rig joint, and how.

Angles are in radians (servo-horn angles: for revolute joints the joint angle, for
prismatic ones displacement × ratio). JointArrays holds the same numbers as arrays for
vectorised mapping and safety. Reading, validating and saving the file: twin.hardware.config."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np

from twin.errors import ConfigError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl.control_table import ITEM
from twin.hardware.realtime import Realtime


class OnExit(StrEnum):
    """What the servos do when twin lets go of the arm: go limp, or hold their position."""

    TORQUE_OFF = "torque_off"
    HOLD = "hold"


# Ticks a servo accepts in position control mode (its position limits' range).
POSITION_RANGE = (ITEM["Min Position Limit"].lo, ITEM["Max Position Limit"].hi)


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
    on_exit: str = OnExit.TORQUE_OFF  # an OnExit
    max_comm_failures: int = 5  # consecutive failed cycles before the fault state
    watchdog_s: float = 0.25  # hold position when no fresh pose arrives for this long
    realtime: str = (
        Realtime.AUTO
    )  # the arm host's scheduling: auto, on, off (twin.hardware.realtime)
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
