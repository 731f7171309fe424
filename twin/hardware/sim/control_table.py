"""Control tables of the simulated X-series servos (Protocol 2.0), after the ROBOTIS e-manual.

Addresses below 64 are EEPROM: writable only while Torque Enable (64) is 0. Values outside a
field's range give a Data Range error; values outside a limit set in another field (Goal
Position outside Min/Max Position Limit, Profile Velocity above Velocity Limit, ...) give a
Data Limit error, as on the real servo.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from twin.errors import HardwareError

EEPROM_END = 64

# Baud Rate (8) register value -> bits per second.
BAUD_RATES_X = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
                6: 4_000_000, 7: 4_500_000}  # fmt: skip

# Hardware Error Status (70) bits.
HW_INPUT_VOLTAGE = 0x01
HW_OVERHEATING = 0x04
HW_MOTOR_ENCODER = 0x08
HW_ELECTRICAL_SHOCK = 0x10
HW_OVERLOAD = 0x20

HARDWARE_ERROR_NAMES = {
    HW_INPUT_VOLTAGE: "input voltage",
    HW_OVERHEATING: "overheating",
    HW_MOTOR_ENCODER: "motor encoder",
    HW_ELECTRICAL_SHOCK: "electrical shock",
    HW_OVERLOAD: "overload",
}

# Operating Mode (11) values.
MODE_CURRENT = 0
MODE_VELOCITY = 1
MODE_POSITION = 3
MODE_EXTENDED_POSITION = 4
MODE_CURRENT_POSITION = 5
MODE_PWM = 16

# Physical units of the X series.
RPM_PER_VELOCITY_UNIT = 0.229
REV_PER_MIN2_PER_ACCEL_UNIT = 214.577
TICKS_PER_REV = 4096
TICKS_PER_S_PER_VELOCITY_UNIT = RPM_PER_VELOCITY_UNIT * TICKS_PER_REV / 60.0  # 15.633
TICKS_PER_S2_PER_ACCEL_UNIT = REV_PER_MIN2_PER_ACCEL_UNIT * TICKS_PER_REV / 3600.0  # 244.14
RETURN_DELAY_S_PER_UNIT = 2e-6


class ControlTableError(HardwareError):
    """An unknown field name or model."""


@dataclass(frozen=True)
class Field:
    """One control-table item: ``lo``/``hi`` bound what a write may store."""

    name: str
    address: int
    size: int
    access: str  # "R" or "RW"
    default: int = 0
    lo: int = 0
    hi: int = 0
    signed: bool = False
    choices: tuple[int, ...] | None = None  # allowed values where the range has holes

    @property
    def eeprom(self) -> bool:
        return self.address < EEPROM_END

    @property
    def writable(self) -> bool:
        return self.access == "RW"

    def in_range(self, value: int) -> bool:
        if self.choices is not None:
            return value in self.choices
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class ModelSpec:
    """A servo model: its control table and the physics the simulator needs."""

    name: str
    model_number: int
    firmware: int
    fields: tuple[Field, ...]
    table_size: int
    baud_rates: dict[int, int]
    no_load_rpm: float  # at nominal voltage
    current_unit_ma: float  # Present/Goal Current unit (XL430: load in 0.1 %)
    nominal_voltage: float
    stall_current_ma: float
    by_name: dict[str, Field] = field(init=False, repr=False, compare=False)
    by_address: dict[int, Field] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_name", {f.name: f for f in self.fields})
        object.__setattr__(self, "by_address", {f.address: f for f in self.fields})

    def field(self, name: str) -> Field:
        try:
            return self.by_name[name]
        except KeyError:
            raise ControlTableError(
                f"{self.name} has no control-table item {name!r}; items: {', '.join(self.by_name)}"
            ) from None

    def default_table(self) -> bytearray:
        table = bytearray(self.table_size)
        for f in self.fields:
            table[f.address : f.address + f.size] = f.default.to_bytes(
                f.size, "little", signed=f.signed
            )
        return table


def _f(name, address, size, access, default=0, lo=0, hi=None, signed=False, choices=None):
    if hi is None:
        hi = (1 << (8 * size - (1 if signed else 0))) - 1
    return Field(name, address, size, access, default, lo, hi, signed, choices)


_POS_LIMIT = 1_048_575  # extended position range
_XM430_FIELDS = (
    # EEPROM
    _f("Model Number", 0, 2, "R", 1020),
    _f("Model Information", 2, 4, "R", 0),
    _f("Firmware Version", 6, 1, "R", 46),
    _f("ID", 7, 1, "RW", 1, 0, 252),
    _f("Baud Rate", 8, 1, "RW", 1, 0, 7),
    _f("Return Delay Time", 9, 1, "RW", 250, 0, 254),
    _f("Drive Mode", 10, 1, "RW", 0, 0, 13),
    _f("Operating Mode", 11, 1, "RW", 3, choices=(0, 1, 3, 4, 5, 16)),
    _f("Secondary ID", 12, 1, "RW", 255, 0, 255),
    _f("Protocol Type", 13, 1, "RW", 2, 1, 2),
    _f("Homing Offset", 20, 4, "RW", 0, -_POS_LIMIT, _POS_LIMIT, signed=True),
    _f("Moving Threshold", 24, 4, "RW", 10, 0, 1023),
    _f("Temperature Limit", 31, 1, "RW", 80, 0, 100),
    _f("Max Voltage Limit", 32, 2, "RW", 160, 95, 160),
    _f("Min Voltage Limit", 34, 2, "RW", 95, 95, 160),
    _f("PWM Limit", 36, 2, "RW", 885, 0, 885),
    _f("Current Limit", 38, 2, "RW", 1193, 0, 1193),
    _f("Velocity Limit", 44, 4, "RW", 200, 0, 1023),
    _f("Max Position Limit", 48, 4, "RW", 4095, 0, 4095),
    _f("Min Position Limit", 52, 4, "RW", 0, 0, 4095),
    _f("Startup Configuration", 60, 1, "RW", 0, 0, 3),
    _f("Shutdown", 63, 1, "RW", 52, 0, 255),
    # RAM
    _f("Torque Enable", 64, 1, "RW", 0, 0, 1),
    _f("LED", 65, 1, "RW", 0, 0, 1),
    _f("Status Return Level", 68, 1, "RW", 2, 0, 2),
    _f("Registered Instruction", 69, 1, "R", 0),
    _f("Hardware Error Status", 70, 1, "R", 0),
    _f("Velocity I Gain", 76, 2, "RW", 1920, 0, 16383),
    _f("Velocity P Gain", 78, 2, "RW", 100, 0, 16383),
    _f("Position D Gain", 80, 2, "RW", 0, 0, 16383),
    _f("Position I Gain", 82, 2, "RW", 0, 0, 16383),
    _f("Position P Gain", 84, 2, "RW", 800, 0, 16383),
    _f("Feedforward 2nd Gain", 88, 2, "RW", 0, 0, 16383),
    _f("Feedforward 1st Gain", 90, 2, "RW", 0, 0, 16383),
    _f("Bus Watchdog", 98, 1, "RW", 0, 0, 127),
    _f("Goal PWM", 100, 2, "RW", 885, -885, 885, signed=True),
    _f("Goal Current", 102, 2, "RW", 1193, -1193, 1193, signed=True),
    _f("Goal Velocity", 104, 4, "RW", 0, -1023, 1023, signed=True),
    _f("Profile Acceleration", 108, 4, "RW", 0, 0, 32767),
    _f("Profile Velocity", 112, 4, "RW", 0, 0, 32767),
    _f("Goal Position", 116, 4, "RW", 0, -_POS_LIMIT, _POS_LIMIT, signed=True),
    _f("Realtime Tick", 120, 2, "R", 0),
    _f("Moving", 122, 1, "R", 0),
    _f("Moving Status", 123, 1, "R", 0),
    _f("Present PWM", 124, 2, "R", 0, signed=True),
    _f("Present Current", 126, 2, "R", 0, signed=True),
    _f("Present Velocity", 128, 4, "R", 0, signed=True),
    _f("Present Position", 132, 4, "R", 0, signed=True),
    _f("Velocity Trajectory", 136, 4, "R", 0, signed=True),
    _f("Position Trajectory", 140, 4, "R", 0, signed=True),
    _f("Present Input Voltage", 144, 2, "R", 120),
    _f("Present Temperature", 146, 1, "R", 30),
    _f("Backup Ready", 147, 1, "R", 0),
)


def _derive(fields: tuple[Field, ...], changes: dict[str, dict], drop: tuple[str, ...] = ()):
    out = []
    for f in fields:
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
    fields=_XM430_FIELDS,
    table_size=662,
    baud_rates=BAUD_RATES_X,
    no_load_rpm=46.0,
    current_unit_ma=2.69,
    nominal_voltage=12.0,
    stall_current_ma=2300.0,
)

XL430_W250 = ModelSpec(
    name="XL430-W250",
    model_number=1060,
    firmware=46,
    fields=_derive(
        _XM430_FIELDS,
        {
            "Model Number": {"default": 1060},
            "Drive Mode": {"hi": 5},
            "Operating Mode": {"choices": (1, 3, 4, 16)},
            "Temperature Limit": {"default": 72},
            "Max Voltage Limit": {"default": 140, "lo": 60, "hi": 140},
            "Min Voltage Limit": {"default": 60, "lo": 60, "hi": 140},
            "Velocity Limit": {"default": 265},
            "Goal Velocity": {"lo": -1023, "hi": 1023},
            "Present Current": {"name": "Present Load"},
        },
        drop=("Current Limit", "Goal Current", "Startup Configuration"),
    ),
    table_size=662,
    baud_rates=BAUD_RATES_X,
    no_load_rpm=57.0,
    current_unit_ma=1.0,  # Present Load is in 0.1 % of max torque; treated as mA-like
    nominal_voltage=11.1,
    stall_current_ma=1400.0,
)

XL330_M288 = ModelSpec(
    name="XL330-M288",
    model_number=1200,
    firmware=46,
    fields=_derive(
        _XM430_FIELDS,
        {
            "Model Number": {"default": 1200},
            "Baud Rate": {"hi": 6},
            "Temperature Limit": {"default": 70},
            "Max Voltage Limit": {"default": 70, "lo": 31, "hi": 70},
            "Min Voltage Limit": {"default": 35, "lo": 31, "hi": 70},
            "Current Limit": {"default": 1750, "hi": 1750},
            "Goal Current": {"default": 1750, "lo": -1750, "hi": 1750},
            "Velocity Limit": {"default": 445, "hi": 2047},
            "Goal Velocity": {"lo": -2047, "hi": 2047},
            "Position P Gain": {"default": 400},
            "Velocity I Gain": {"default": 1000},
            "Velocity P Gain": {"default": 180},
            "Present Input Voltage": {"default": 50},
        },
    ),
    table_size=662,
    baud_rates={k: v for k, v in BAUD_RATES_X.items() if k <= 6},
    no_load_rpm=103.0,
    current_unit_ma=1.0,
    nominal_voltage=5.0,
    stall_current_ma=1470.0,
)

MODELS: dict[str, ModelSpec] = {m.name: m for m in (XM430_W350, XL430_W250, XL330_M288)}
MODELS_BY_NUMBER: dict[int, ModelSpec] = {m.model_number: m for m in MODELS.values()}


def model_spec(model: str | int | ModelSpec) -> ModelSpec:
    """Look a model up by name ("XM430-W350", case-insensitive) or model number (1020)."""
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
        f"unknown servo model {model!r}; simulated models: "
        + ", ".join(f"{m.name} ({m.model_number})" for m in MODELS.values())
    )


def baud_register_value(spec: ModelSpec, baudrate: int) -> int:
    """The Baud Rate (8) register value for ``baudrate`` bits per second."""
    for value, bps in spec.baud_rates.items():
        if bps == baudrate:
            return value
    raise ControlTableError(
        f"{spec.name} does not support {baudrate} baud; supported: "
        + ", ".join(str(b) for b in spec.baud_rates.values())
    )
