"""A simulated servo's control-table memory: the bytes, the items in them, and the access rules.

:class:`ControlTableMemory` holds the table of one servo (EEPROM below address 64, RAM above)
and answers what a Read returns (Indirect Data included) and what a Write would be refused
with: an unknown or read-only item, a write that cuts an item, EEPROM while torque is on, a
value out of its item's range or beyond its limit (Goal Position in position mode, Goal
Velocity, Current and PWM), a goal after the Bus Watchdog expired. It also keeps what a
Reg Write registered and what a Control Table Backup stored. What a write sets in motion is
the servo's business (twin.hardware.sim.servo).
"""

from __future__ import annotations

import struct

from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p

# Addresses used on the hot path, from the control table (the same on every X-series model).
A = {name: item.address for name, item in ct.ITEM.items()}
A_FIRMWARE = A["Firmware Version"]
A_ID = A["ID"]
A_BAUD = A["Baud Rate"]
A_RETURN_DELAY = A["Return Delay Time"]
A_DRIVE_MODE = A["Drive Mode"]
A_OPERATING_MODE = A["Operating Mode"]
A_HOMING_OFFSET = A["Homing Offset"]
A_MOVING_THRESHOLD = A["Moving Threshold"]
A_TEMPERATURE_LIMIT = A["Temperature Limit"]
A_MAX_VOLTAGE = A["Max Voltage Limit"]
A_MIN_VOLTAGE = A["Min Voltage Limit"]
A_VELOCITY_LIMIT = A["Velocity Limit"]
A_MAX_POSITION = A["Max Position Limit"]
A_MIN_POSITION = A["Min Position Limit"]
A_SHUTDOWN = A["Shutdown"]
A_TORQUE_ENABLE = A["Torque Enable"]
A_STATUS_RETURN_LEVEL = A["Status Return Level"]
A_REGISTERED = A["Registered Instruction"]
A_HW_ERROR = A["Hardware Error Status"]
A_GOAL_PWM = A["Goal PWM"]
A_GOAL_CURRENT = A["Goal Current"]
A_GOAL_VELOCITY = A["Goal Velocity"]
A_PROFILE_ACCELERATION = A["Profile Acceleration"]
A_PROFILE_VELOCITY = A["Profile Velocity"]
A_GOAL_POSITION = A["Goal Position"]
A_REALTIME_TICK = A["Realtime Tick"]
A_PRESENT_TEMPERATURE = A["Present Temperature"]
A_PWM_LIMIT = A["PWM Limit"]
A_CURRENT_LIMIT = A["Current Limit"]
A_VELOCITY_I_GAIN = A["Velocity I Gain"]
A_VELOCITY_P_GAIN = A["Velocity P Gain"]
A_POSITION_D_GAIN = A["Position D Gain"]
A_POSITION_I_GAIN = A["Position I Gain"]
A_POSITION_P_GAIN = A["Position P Gain"]
A_FF2 = A["Feedforward 2nd Gain"]
A_FF1 = A["Feedforward 1st Gain"]
A_BUS_WATCHDOG = A["Bus Watchdog"]
A_PROTOCOL_TYPE = A["Protocol Type"]
A_STARTUP = A["Startup Configuration"]
A_SECONDARY_ID = A["Secondary ID"]
A_BACKUP_READY = A["Backup Ready"]

# Realtime Tick .. Present Temperature (120-146), packed in one call on every read.
PRESENT = struct.Struct("<HBBhhiiiiHB")
assert PRESENT.size == A_PRESENT_TEMPERATURE + 1 - A_REALTIME_TICK
PRESENT_START, PRESENT_END = A_REALTIME_TICK, A_PRESENT_TEMPERATURE + 1

BACKUP_KEY = b"CTRL"  # the Control Table Backup instruction's parameter after its option
GOALS = (A_GOAL_PWM, A_GOAL_CURRENT, A_GOAL_VELOCITY, A_GOAL_POSITION)
WATCHDOG_EXPIRED = 0xFF  # what Bus Watchdog reads once it expired


def get_int(table: bytearray, address: int, size: int, signed: bool = False) -> int:
    return int.from_bytes(table[address : address + size], "little", signed=signed)


def put_int(table: bytearray, address: int, size: int, value: int, signed: bool = False) -> None:
    """Store ``value`` little-endian, saturated to what ``size`` bytes hold."""
    lo = -(1 << (8 * size - 1)) if signed else 0
    hi = (1 << (8 * size - 1)) - 1 if signed else (1 << (8 * size)) - 1
    value = min(max(int(value), lo), hi)
    table[address : address + size] = value.to_bytes(size, "little", signed=signed)


def homing_offset_in_effect(mode: int, homing_offset: int) -> int:
    """The Homing Offset in effect: position mode ignores one beyond ±1024."""
    if mode == ct.MODE_POSITION and abs(homing_offset) > ct.HOMING_OFFSET_POSITION_MODE:
        return 0
    return homing_offset


def touches_goal(address: int, end: int) -> bool:
    """Whether bytes ``address``..``end`` overlap a goal item (PWM, current, velocity, position)."""
    return any(address < g + 2 and g < end for g in GOALS)


class ControlTableMemory:
    """The control table of one servo of model ``spec``, at its factory defaults."""

    def __init__(self, spec: ct.ModelSpec):
        self.spec = spec
        self.table = spec.default_table()
        # Indirect Data address -> its Indirect Address item's address
        self.indirect = {
            f.address: spec.item(f.name.replace("Data", "Address")).address
            for f in spec.items
            if f.name.startswith("Indirect Data")
        }
        self.registered: tuple[int, bytes] | None = None  # a Reg Write waiting for Action
        self.backup: bytes | None = None  # RAM saved by a Control Table Backup

    @property
    def torque_enabled(self) -> bool:
        return self.table[A_TORQUE_ENABLE] == 1

    @property
    def shutdown_error(self) -> int:
        """The Hardware Error Status bits that Shutdown turns torque off for (0: none)."""
        return self.table[A_HW_ERROR] & self.table[A_SHUTDOWN]

    def homing_offset(self, mode: int | None = None) -> int:
        """The Homing Offset in effect in ``mode`` (default: the present Operating Mode)."""
        mode = self.table[A_OPERATING_MODE] if mode is None else mode
        return homing_offset_in_effect(mode, get_int(self.table, A_HOMING_OFFSET, 4, True))

    # ------------------------------------------------------------------ reads
    def readable(self, address: int, length: int) -> bool:
        return length > 0 and address >= 0 and address + length <= self.spec.table_size

    def shows_present(self, address: int, length: int) -> bool:
        """Whether a read there returns present values (directly or through Indirect Data)."""
        end = address + length
        if address < PRESENT_END and end > PRESENT_START:
            return True
        return any(a in self.indirect for a in range(address, end))

    def read(self, address: int, length: int) -> bytes:
        end = address + length
        data = bytearray(self.table[address:end])
        for a in range(address, end):
            if a in self.indirect:
                data[a - address] = self.table[self.target(a)]
        return bytes(data)

    def target(self, data_address: int) -> int:
        """The address an Indirect Data byte stands for (itself while it points at one)."""
        target = get_int(self.table, self.indirect[data_address], 2)
        return data_address if target in self.indirect else target

    # ------------------------------------------------------------------ writes
    def check_write(self, address: int, data: bytes) -> int:
        """Error number a Write of ``data`` at ``address`` would get (0 = accepted)."""
        end = address + len(data)
        if not data or address < 0 or end > self.spec.table_size:
            return p.ERR_ACCESS
        fields = self.spec.by_address
        scratch = bytearray(self.table)
        scratch[address:end] = data
        addr = address
        touched = []
        torque_on = self.torque_enabled
        while addr < end:
            f = fields.get(addr)
            if f is None:
                # inside a field that started before address (partial) or unmapped
                for g in self.spec.items:
                    if g.address < addr < g.address + g.size:
                        return p.ERR_DATA_LENGTH
                return p.ERR_ACCESS
            if addr + f.size > end:
                return p.ERR_DATA_LENGTH
            if not f.writable:
                return p.ERR_ACCESS
            if f.eeprom and torque_on:
                return p.ERR_ACCESS
            value = get_int(scratch, f.address, f.size, f.signed)
            if not f.in_range(value):
                return p.ERR_DATA_RANGE
            touched.append((f, value))
            addr += f.size
        return _limit_error(scratch, touched)

    def watchdog_refuses(self, address: int, data: bytes) -> int:
        """An expired Bus Watchdog refuses goals until cleared (the error number, or 0)."""
        if self.table[A_BUS_WATCHDOG] == WATCHDOG_EXPIRED:
            if touches_goal(address, address + len(data)):
                return p.ERR_DATA_RANGE
        return 0

    def touches_indirect(self, address: int, end: int) -> bool:
        return any(a in self.indirect for a in range(address, min(end, self.spec.table_size)))

    def indirect_runs(self, address: int, data: bytes) -> list[tuple[int, bytes]]:
        """Where a write through Indirect Data lands: each byte where its Indirect Address
        points, runs of consecutive targets together (so a 4-byte goal stays whole)."""
        runs: list[list] = []
        for k, byte in enumerate(data):
            a = address + k
            target = self.target(a) if a in self.indirect else a
            if runs and runs[-1][0] + len(runs[-1][1]) == target:
                runs[-1][1].append(byte)
            else:
                runs.append([target, bytearray((byte,))])
        return [(target, bytes(run)) for target, run in runs]

    def store(self, address: int, data: bytes) -> bytes:
        """Write ``data`` (already checked); returns the bytes it replaced. A shutdown error
        holds torque off until reboot."""
        end = address + len(data)
        old = bytes(self.table[address:end])
        block_torque = (
            address <= A_TORQUE_ENABLE < end
            and data[A_TORQUE_ENABLE - address] == 1
            and self.shutdown_error
        )
        self.table[address:end] = data
        if block_torque:
            self.table[A_TORQUE_ENABLE] = 0
        return old

    def register(self, address: int, data: bytes) -> None:
        """Reg Write (already checked): keep the write for Action."""
        self.registered = (address, bytes(data))
        self.table[A_REGISTERED] = 1

    def take_registered(self) -> tuple[int, bytes] | None:
        """Action: the registered write, once (None if there is none)."""
        registered, self.registered = self.registered, None
        if registered is not None:
            self.table[A_REGISTERED] = 0
        return registered

    # ------------------------------------------------------------------ resets
    def reset_ram(self, goal_position: int) -> None:
        """RAM back to its defaults (a reboot), holding at ``goal_position``."""
        self.table[ct.EEPROM_END :] = self.spec.default_table()[ct.EEPROM_END :]
        self.registered = None
        put_int(self.table, A_GOAL_POSITION, 4, goal_position, True)
        self.table[A_BACKUP_READY] = 1 if self.backup is not None else 0

    def reset_eeprom(self, option: int) -> None:
        """A factory reset's EEPROM (0xFF all, 0x01 all but ID, 0x02 all but ID and baud)."""
        keep_id = self.table[A_ID]
        keep_baud = self.table[A_BAUD]
        self.table[: ct.EEPROM_END] = self.spec.default_table()[: ct.EEPROM_END]
        if option in (0x01, 0x02):
            self.table[A_ID] = keep_id
        if option == 0x02:
            self.table[A_BAUD] = keep_baud

    def save_backup(self) -> None:
        self.backup = bytes(self.table[ct.EEPROM_END :])
        self.table[A_BACKUP_READY] = 1

    def restore_backup(self) -> None:
        """The backed-up values of the writable RAM items (not torque, not the goals)."""
        assert self.backup is not None, "the servo restores only once a backup is saved"
        for f in self.spec.items:
            if f.eeprom or not f.writable or f.address in (A_TORQUE_ENABLE, *GOALS):
                continue
            start = f.address - ct.EEPROM_END
            self.table[f.address : f.end] = self.backup[start : start + f.size]

    def expire_watchdog(self, goal_position: int) -> None:
        """No instruction for Bus Watchdog × 20 ms: the goals stop (holding at
        ``goal_position``) and Bus Watchdog reads 0xFF, which refuses goals until cleared."""
        t = self.table
        t[A_BUS_WATCHDOG] = WATCHDOG_EXPIRED
        put_int(t, A_GOAL_VELOCITY, 4, 0, True)
        put_int(t, A_GOAL_PWM, 2, 0, True)
        if self.spec.has("Goal Current"):
            put_int(t, A_GOAL_CURRENT, 2, 0, True)
        put_int(t, A_GOAL_POSITION, 4, goal_position, True)

    def limit_errors(self, temperature_c: float, input_voltage: float) -> int:
        """Hardware Error Status with the bits the temperature and voltage limits add."""
        t = self.table
        err = t[A_HW_ERROR]
        if temperature_c >= t[A_TEMPERATURE_LIMIT]:
            err |= ct.HW_OVERHEATING
        volts10 = round(input_voltage * 10)
        if not get_int(t, A_MIN_VOLTAGE, 2) <= volts10 <= get_int(t, A_MAX_VOLTAGE, 2):
            err |= ct.HW_INPUT_VOLTAGE
        return err


def _limit_error(scratch: bytearray, touched: list[tuple[ct.Item, int]]) -> int:
    """ERR_DATA_LIMIT where a written goal is beyond its limit in the table as written."""
    mode = scratch[A_OPERATING_MODE]
    for f, value in touched:
        a = f.address
        if a == A_GOAL_POSITION and mode == ct.MODE_POSITION:
            lo = get_int(scratch, A_MIN_POSITION, 4)
            hi = get_int(scratch, A_MAX_POSITION, 4)
            if not lo <= value <= hi:
                return p.ERR_DATA_LIMIT
        elif a == A_GOAL_VELOCITY and abs(value) > get_int(scratch, A_VELOCITY_LIMIT, 4):
            return p.ERR_DATA_LIMIT
        elif a == A_GOAL_CURRENT and abs(value) > get_int(scratch, A_CURRENT_LIMIT, 2):
            return p.ERR_DATA_LIMIT
        elif a == A_GOAL_PWM and abs(value) > get_int(scratch, A_PWM_LIMIT, 2):
            return p.ERR_DATA_LIMIT
    return 0
