"""DYNAMIXEL X-series control tables (Protocol 2.0) as data, after the ROBOTIS e-Manual.

One entry per servo model: every control-table item (name as the e-Manual writes it,
address, size, access, initial value, range, unit), the model number, the baud rates its
Baud Rate item selects, and the motor's datasheet figures (stall torque and current, no-load
speed at the nominal voltage, gear ratio). The bus, the simulated servo, config validation
and `twin scan` all read this module; adding a model is one entry in ``MODELS``.

Addresses below 64 are EEPROM: writable only while Torque Enable (64) is 0. A value outside
an item's range is a Data Range error; a value beyond a limit held in another item (Goal
Position outside the position limits, Goal Velocity above Velocity Limit, ...) is a Data
Limit error, as on the servo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

from twin.errors import HardwareError

# Hardware Error Status (70) bits (twin.hardware.dxl.errors), for the tables' users
from twin.hardware.dxl.errors import (  # noqa: F401 (re-exported)
    HARDWARE_ERROR_NAMES,
    HW_ELECTRICAL_SHOCK,
    HW_INPUT_VOLTAGE,
    HW_MOTOR_ENCODER,
    HW_OVERHEATING,
    HW_OVERLOAD,
)

EEPROM_END = 64
TABLE_SIZE = 662  # X series: the last item, Indirect Data 56, is at 661
TICKS_PER_REV = 4096

# Baud Rate (8) value -> bits per second, as the X series' e-Manual pages list them.
BAUD_RATES_X: dict[int, int] = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000,
                                5: 3_000_000, 6: 4_000_000, 7: 4_500_000}  # fmt: skip
FACTORY_BAUDRATE = 57_600  # Baud Rate 1: what a new or factory-reset servo listens at


class OperatingMode(IntEnum):
    """Operating Mode (11) values: what a servo's goal is."""

    CURRENT = 0
    VELOCITY = 1
    POSITION = 3
    EXTENDED_POSITION = 4
    CURRENT_POSITION = 5
    PWM = 16


MODE_CURRENT = OperatingMode.CURRENT
MODE_VELOCITY = OperatingMode.VELOCITY
MODE_POSITION = OperatingMode.POSITION
MODE_EXTENDED_POSITION = OperatingMode.EXTENDED_POSITION
MODE_CURRENT_POSITION = OperatingMode.CURRENT_POSITION
MODE_PWM = OperatingMode.PWM
OPERATING_MODES = {m.name.lower(): m for m in OperatingMode}

# Units of the X series.
RPM_PER_VELOCITY_UNIT = 0.229
REV_PER_MIN2_PER_ACCEL_UNIT = 214.577
TICKS_PER_S_PER_VELOCITY_UNIT = RPM_PER_VELOCITY_UNIT * TICKS_PER_REV / 60.0  # 15.633
TICKS_PER_S2_PER_ACCEL_UNIT = REV_PER_MIN2_PER_ACCEL_UNIT * TICKS_PER_REV / 3600.0  # 244.14
RAD_PER_TICK = 2 * math.pi / TICKS_PER_REV
RAD_S_PER_VELOCITY_UNIT = RPM_PER_VELOCITY_UNIT * 2 * math.pi / 60.0
RAD_S2_PER_ACCEL_UNIT = REV_PER_MIN2_PER_ACCEL_UNIT * 2 * math.pi / 3600.0
RETURN_DELAY_S_PER_UNIT = 2e-6

# Fast Sync Read (0x8A): the first firmware of each family that answers it (e-Manual).
FAST_SYNC_READ_FIRMWARE_X430 = 45  # X430 and X540 series
FAST_SYNC_READ_FIRMWARE_X330 = 46


class ControlTableError(HardwareError):
    """An unknown item name, model or baud rate."""


@dataclass(frozen=True)
class Item:
    """One control-table item. ``lo``/``hi`` (or ``choices``) bound what a write may store."""

    name: str
    address: int
    size: int
    access: str  # "R" or "RW"
    default: int = 0
    lo: int = 0
    hi: int = 0
    signed: bool = False
    choices: tuple[int, ...] | None = None  # allowed values where the range has holes
    unit: str = ""

    @property
    def eeprom(self) -> bool:
        return self.address < EEPROM_END

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    @property
    def end(self) -> int:
        return self.address + self.size

    def in_range(self, value: int) -> bool:
        if self.choices is not None:
            return value in self.choices
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class Motor:
    """Datasheet figures of a servo's motor and gearbox, at ``nominal_voltage``."""

    nominal_voltage: float  # V
    stall_torque_nm: float  # at the horn
    stall_current_a: float
    no_load_rpm: float  # at the horn
    gear_ratio: float
    # at the motor shaft, kg·m²; datasheets do not give it: an estimate for the motor's size
    # (coreless X430: 0.8 g·cm², so the horn sees 0.8e-7 × 353.5² = 0.010 kg·m²)
    rotor_inertia: float = 0.8e-7

    @property
    def no_load_rad_s(self) -> float:
        return self.no_load_rpm * 2 * math.pi / 60.0


@dataclass(frozen=True)
class ModelSpec:
    """A servo model: its control table, baud rates and motor."""

    name: str
    model_number: int
    firmware: int
    items: tuple[Item, ...]
    motor: Motor
    current_unit_ma: float  # Present/Goal Current unit; XL430 reports Present Load instead
    baud_rates: dict[int, int] = field(default_factory=lambda: dict(BAUD_RATES_X))
    table_size: int = TABLE_SIZE
    # the first firmware that answers Fast Sync Read (0x8A); None: no firmware does. The
    # e-Manual's Protocol 2.0 page: X430/540 from v45 (2XL/2XC never), X330 from v46
    fast_sync_read_firmware: int | None = FAST_SYNC_READ_FIRMWARE_X430
    by_name: dict[str, Item] = field(init=False, repr=False, compare=False)
    by_address: dict[int, Item] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_name", {f.name: f for f in self.items})
        object.__setattr__(self, "by_address", {f.address: f for f in self.items})

    def item(self, name: str) -> Item:
        try:
            return self.by_name[name]
        except KeyError:
            raise ControlTableError(
                f"{self.name} has no control-table item {name!r}; items: {', '.join(self.by_name)}"
            ) from None

    def has(self, name: str) -> bool:
        return name in self.by_name

    def default_table(self) -> bytearray:
        table = bytearray(self.table_size)
        for f in self.items:
            table[f.address : f.end] = f.default.to_bytes(f.size, "little", signed=f.signed)
        return table

    def has_fast_sync_read(self, firmware: int) -> bool:
        """Whether a servo of this model with this Firmware Version answers Fast Sync Read."""
        first = self.fast_sync_read_firmware
        return first is not None and firmware >= first

    def baud_code(self, baudrate: int) -> int:
        """The Baud Rate (8) value for ``baudrate`` bits per second."""
        for value, bps in self.baud_rates.items():
            if bps == baudrate:
                return value
        raise ControlTableError(
            f"{self.name} does not support {baudrate} baud; supported: "
            + ", ".join(str(b) for b in self.baud_rates.values())
        )


def _i(name, address, size, access, default=0, lo=0, hi=None, unit="", signed=False, choices=None):
    if hi is None:
        hi = (1 << (8 * size - (1 if signed else 0))) - 1
    return Item(name, address, size, access, default, lo, hi, signed, choices, unit)


_POS_LIMIT = 1_048_575  # Goal Position range in extended position mode
HOMING_OFFSET_LIMIT = 1_044_479
HOMING_OFFSET_POSITION_MODE = 1024  # position mode ignores a larger Homing Offset
_XM430_ITEMS = (
    # EEPROM
    _i("Model Number", 0, 2, "R", 1020),
    _i("Model Information", 2, 4, "R", 0),
    _i("Firmware Version", 6, 1, "R", 46),
    _i("ID", 7, 1, "RW", 1, 0, 252),
    _i("Baud Rate", 8, 1, "RW", 1, 0, 7),
    _i("Return Delay Time", 9, 1, "RW", 250, 0, 254, "2 µs"),
    _i("Drive Mode", 10, 1, "RW", 0, 0, 13),
    _i("Operating Mode", 11, 1, "RW", 3, choices=(0, 1, 3, 4, 5, 16)),
    _i("Secondary ID", 12, 1, "RW", 255, 0, 255),
    _i("Protocol Type", 13, 1, "RW", 2, 1, 2),
    _i(
        "Homing Offset",
        20,
        4,
        "RW",
        0,
        -HOMING_OFFSET_LIMIT,
        HOMING_OFFSET_LIMIT,
        "1 pulse",
        signed=True,
    ),  # fmt: skip
    _i("Moving Threshold", 24, 4, "RW", 10, 0, 1023, "0.229 rpm"),
    _i("Temperature Limit", 31, 1, "RW", 80, 0, 100, "1 °C"),
    _i("Max Voltage Limit", 32, 2, "RW", 160, 95, 160, "0.1 V"),
    _i("Min Voltage Limit", 34, 2, "RW", 95, 95, 160, "0.1 V"),
    _i("PWM Limit", 36, 2, "RW", 885, 0, 885, "0.113 %"),
    _i("Current Limit", 38, 2, "RW", 1193, 0, 1193, "2.69 mA"),
    _i("Velocity Limit", 44, 4, "RW", 200, 0, 1023, "0.229 rpm"),
    _i("Max Position Limit", 48, 4, "RW", 4095, 0, 4095, "1 pulse"),
    _i("Min Position Limit", 52, 4, "RW", 0, 0, 4095, "1 pulse"),
    _i("Startup Configuration", 60, 1, "RW", 0, 0, 3),
    _i("Shutdown", 63, 1, "RW", 52, 0, 255),
    # RAM
    _i("Torque Enable", 64, 1, "RW", 0, 0, 1),
    _i("LED", 65, 1, "RW", 0, 0, 1),
    _i("Status Return Level", 68, 1, "RW", 2, 0, 2),
    _i("Registered Instruction", 69, 1, "R", 0),
    _i("Hardware Error Status", 70, 1, "R", 0),
    _i("Velocity I Gain", 76, 2, "RW", 1920, 0, 16383),
    _i("Velocity P Gain", 78, 2, "RW", 100, 0, 16383),
    _i("Position D Gain", 80, 2, "RW", 0, 0, 16383),
    _i("Position I Gain", 82, 2, "RW", 0, 0, 16383),
    _i("Position P Gain", 84, 2, "RW", 800, 0, 16383),
    _i("Feedforward 2nd Gain", 88, 2, "RW", 0, 0, 16383),
    _i("Feedforward 1st Gain", 90, 2, "RW", 0, 0, 16383),
    _i("Bus Watchdog", 98, 1, "RW", 0, 0, 127, "20 ms", signed=True),  # -1: it expired
    _i("Goal PWM", 100, 2, "RW", 885, -885, 885, "0.113 %", signed=True),
    _i("Goal Current", 102, 2, "RW", 1193, -1193, 1193, "2.69 mA", signed=True),
    _i("Goal Velocity", 104, 4, "RW", 0, -1023, 1023, "0.229 rpm", signed=True),
    _i("Profile Acceleration", 108, 4, "RW", 0, 0, 32767, "214.577 rev/min²"),
    _i("Profile Velocity", 112, 4, "RW", 0, 0, 32767, "0.229 rpm"),
    _i("Goal Position", 116, 4, "RW", 0, -_POS_LIMIT, _POS_LIMIT, "1 pulse", signed=True),
    _i("Realtime Tick", 120, 2, "R", 0, unit="1 ms"),
    _i("Moving", 122, 1, "R", 0),
    _i("Moving Status", 123, 1, "R", 0),
    _i("Present PWM", 124, 2, "R", 0, signed=True),
    _i("Present Current", 126, 2, "R", 0, unit="2.69 mA", signed=True),
    _i("Present Velocity", 128, 4, "R", 0, unit="0.229 rpm", signed=True),
    _i("Present Position", 132, 4, "R", 0, unit="1 pulse", signed=True),
    _i("Velocity Trajectory", 136, 4, "R", 0, unit="0.229 rpm", signed=True),
    _i("Position Trajectory", 140, 4, "R", 0, unit="1 pulse", signed=True),
    _i("Present Input Voltage", 144, 2, "R", 120, unit="0.1 V"),
    _i("Present Temperature", 146, 1, "R", 30, unit="1 °C"),
    _i("Backup Ready", 147, 1, "R", 0),
)


def _indirect(groups: tuple[tuple[int, int, int], ...], last: int) -> tuple[Item, ...]:
    """Indirect Address k (2 bytes each, initially pointing at Indirect Data k) and Indirect
    Data k (1 byte each): ``groups`` of (first k, Indirect Address address, count)."""
    out = []
    for first, address, count in groups:
        data = address + 2 * count
        for n in range(count):
            k = first + n
            out.append(_i(f"Indirect Address {k}", address + 2 * n, 2, "RW", data + n, 64, last))
            out.append(_i(f"Indirect Data {k}", data + n, 1, "RW", 0, 0, 255))
    return tuple(out)


_XM430_ITEMS += _indirect(((1, 168, 28), (29, 578, 28)), TABLE_SIZE - 1)


def derive(items: tuple[Item, ...], changes: dict[str, dict], drop: tuple[str, ...] = ()):
    """``items`` with some changed (``replace`` keyword arguments per name) or dropped."""
    unknown = (set(changes) | set(drop)) - {f.name for f in items}
    if unknown:
        raise ControlTableError(f"no such items to derive from: {', '.join(sorted(unknown))}")
    out = []
    for f in items:
        if f.name in drop:
            continue
        if f.name in changes:
            f = replace(f, **changes[f.name])
        out.append(f)
    return tuple(out)


XM430_W350 = ModelSpec(
    name="XM430-W350",
    model_number=1020,
    firmware=46,
    items=_XM430_ITEMS,
    motor=Motor(12.0, 4.1, 2.3, 46.0, 353.5),
    current_unit_ma=2.69,
)

XL430_W250 = ModelSpec(
    name="XL430-W250",
    model_number=1060,
    firmware=46,
    items=derive(
        _XM430_ITEMS,
        {
            "Model Number": {"default": 1060},
            "Operating Mode": {"choices": (1, 3, 4, 16)},
            "Temperature Limit": {"default": 72},
            "Max Voltage Limit": {"default": 140, "lo": 60, "hi": 140},
            "Min Voltage Limit": {"default": 60, "lo": 60, "hi": 140},
            "Velocity Limit": {"default": 265},
            "Velocity I Gain": {"default": 1000},
            "Position D Gain": {"default": 4000},
            "Position P Gain": {"default": 640},
            "Present Current": {"name": "Present Load", "lo": -1000, "hi": 1000, "unit": "0.1 %"},
        },
        drop=("Current Limit", "Goal Current"),
    ),
    motor=Motor(11.1, 1.4, 1.3, 57.0, 258.5, 1.0e-7),
    current_unit_ma=1.0,  # Present Load is in 0.1 % of max torque; treated as mA-like
)

_XL330_SIZE = 228  # Indirect Data 20, the last item, is at 227
XL330_M288 = ModelSpec(
    name="XL330-M288",
    model_number=1200,
    firmware=46,
    items=derive(
        tuple(f for f in _XM430_ITEMS if not f.name.startswith("Indirect"))
        + (_i("PWM Slope", 62, 1, "RW", 140, 1, 255, "1.977 mV/ms"),)
        + _indirect(((1, 168, 20),), _XL330_SIZE - 1),
        {
            "Model Number": {"default": 1200},
            "Baud Rate": {"hi": 6},
            "Drive Mode": {"hi": 5},
            "Protocol Type": {"lo": 2, "hi": 22},
            "Shutdown": {"default": 53},
            "Temperature Limit": {"default": 70},
            "Max Voltage Limit": {"default": 70, "lo": 31, "hi": 70},
            "Min Voltage Limit": {"default": 35, "lo": 31, "hi": 70},
            "Current Limit": {"default": 1750, "hi": 1750, "unit": "1 mA"},
            "Goal Current": {"default": 1750, "lo": -1750, "hi": 1750, "unit": "1 mA"},
            "Present Current": {"unit": "1 mA"},
            "Velocity Limit": {"default": 445, "hi": 2047},
            "Goal Velocity": {"lo": -2047, "hi": 2047},
            "Position P Gain": {"default": 400},
            "Velocity I Gain": {"default": 1600},
            "Velocity P Gain": {"default": 180},
            "Present Input Voltage": {"default": 50},
        },
    ),
    motor=Motor(5.0, 0.52, 1.47, 103.0, 288.35, 0.3e-7),
    current_unit_ma=1.0,
    baud_rates={k: v for k, v in BAUD_RATES_X.items() if k <= 6},
    table_size=_XL330_SIZE,
    fast_sync_read_firmware=FAST_SYNC_READ_FIRMWARE_X330,
)


def _like(base: ModelSpec, name: str, number: int, motor: Motor, **changes) -> ModelSpec:
    """A model with ``base``'s control table but its own name, number and motor."""
    items = derive(base.items, {"Model Number": {"default": number}, **changes})
    return replace(base, name=name, model_number=number, items=items, motor=motor)


def _current_limit(limit: int) -> dict[str, dict]:
    return {
        "Current Limit": {"default": limit, "hi": limit},
        "Goal Current": {"default": limit, "lo": -limit, "hi": limit},
    }


_X540_PORTS = tuple(
    _i(f"External Port Mode {k}", 55 + k, 1, "RW", 3, 0, 3) for k in (1, 2, 3)
) + tuple(_i(f"External Port Data {k}", 150 + 2 * k, 2, "RW", 0) for k in (1, 2, 3))


def _x540(name: str, number: int, motor: Motor, velocity_limit: int) -> ModelSpec:
    base = replace(XM430_W350, items=XM430_W350.items + _X540_PORTS)
    return _like(
        base, name, number, motor,
        **{"Drive Mode": {"hi": 5}, "Velocity Limit": {"default": velocity_limit}},
        **_current_limit(2047),
    )  # fmt: skip


# Models whose tables follow a sibling's, with the items where the e-Manual differs. The
# Velocity Limit default is the no-load speed in 0.229 rpm (so it is for the models above:
# 200 = 46 rpm, 265 = 61 rpm, 445 = 103 rpm); XH430-W350 and XM540-W270 are checked against
# their e-Manual tables, the others follow their family.
_SIBLINGS = (
    _like(XM430_W350, "XM430-W210", 1030, Motor(12.0, 3.0, 2.3, 77.0, 212.6),
          **{"Velocity Limit": {"default": 330}}),
    _like(XM430_W350, "XH430-W350", 1000, Motor(12.0, 3.4, 1.3, 30.0, 353.5),
          **{"Drive Mode": {"hi": 5}, "Velocity Limit": {"default": 130},
             "Position P Gain": {"default": 900}}, **_current_limit(648)),
    _like(XM430_W350, "XH430-W210", 1010, Motor(12.0, 2.5, 1.3, 52.0, 212.6),
          **{"Drive Mode": {"hi": 5}, "Velocity Limit": {"default": 227},
             "Position P Gain": {"default": 900}}, **_current_limit(648)),
    _x540("XM540-W150", 1130, Motor(12.0, 7.3, 4.4, 53.0, 152.3, 2.0e-7), 230),
    _x540("XM540-W270", 1120, Motor(12.0, 10.6, 4.4, 30.0, 272.5, 2.0e-7), 128),
    replace(_like(XL430_W250, "2XL430-W250", 1090, Motor(12.0, 1.5, 1.4, 61.0, 257.4, 1.0e-7)),
            fast_sync_read_firmware=None),
    _like(XL430_W250, "XC430-W150", 1070, Motor(12.0, 1.4, 1.4, 106.0, 152.0, 1.0e-7)),
    _like(XL430_W250, "XC430-W240", 1080, Motor(12.0, 1.9, 1.4, 70.0, 245.22, 1.0e-7)),
    _like(XL330_M288, "XL330-M077", 1190, Motor(5.0, 0.228, 1.47, 383.0, 77.16, 0.3e-7),
          **{"Velocity Limit": {"default": 1672}}),
)  # fmt: skip

MODELS: dict[str, ModelSpec] = {
    m.name: m
    for m in sorted((XM430_W350, XL430_W250, XL330_M288, *_SIBLINGS), key=lambda m: m.name)
}
MODELS_BY_NUMBER: dict[int, ModelSpec] = {m.model_number: m for m in MODELS.values()}
MODEL_NAMES: dict[int, str] = {m.model_number: m.name for m in MODELS.values()}

# Every rate some X-series model's Baud Rate item selects, ascending.
BAUD_RATES: tuple[int, ...] = tuple(
    sorted({bps for m in MODELS.values() for bps in m.baud_rates.values()})
)

# The items the bus uses: their addresses are the same on every X-series model.
ITEM: dict[str, Item] = dict(XM430_W350.by_name)
for _m in MODELS.values():
    for _name in ("Torque Enable", "Goal Position", "Present Position", "Operating Mode"):
        assert _m.item(_name).address == ITEM[_name].address, (_m.name, _name)


def model_spec(model: str | int | ModelSpec) -> ModelSpec:
    """A model by name ("XM430-W350", case-insensitive) or model number (1020)."""
    if isinstance(model, ModelSpec):
        return model
    if isinstance(model, int):
        if model in MODELS_BY_NUMBER:
            return MODELS_BY_NUMBER[model]
    else:
        for name, spec in MODELS.items():
            if name.lower() == str(model).strip().lower():
                return spec
    raise ControlTableError(
        f"unknown servo model {model!r}; known models: "
        + ", ".join(f"{m.name} ({m.model_number})" for m in MODELS.values())
    )


def model_name(number: int) -> str:
    """The model name of a model number, or "unknown model"."""
    return MODEL_NAMES.get(number, "unknown model")


def common_baud_rates(models) -> tuple[int, ...]:
    """The rates every one of ``models`` (names or numbers) supports, ascending."""
    specs = [model_spec(m) for m in models]
    if not specs:
        return BAUD_RATES
    rates = set(specs[0].baud_rates.values())
    for s in specs[1:]:
        rates &= set(s.baud_rates.values())
    return tuple(sorted(rates))
