"""DYNAMIXEL's error vocabulary (Protocol 2.0, X series), once: the status packet's error
byte, the Hardware Error Status (70) bits and dynamixel-sdk's communication results, each
with its name and its words for messages.

The packet codec, the control tables, the bus and the simulated servos all take their
error numbers and words from here.
"""

from __future__ import annotations

from dynamixel_sdk import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_RX_WAITING,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
)

# Status packet error byte: bits 0-6 hold one error number, bit 7 is the hardware alert.
ERR_RESULT_FAIL = 0x01
ERR_INSTRUCTION = 0x02
ERR_CRC = 0x03
ERR_DATA_RANGE = 0x04
ERR_DATA_LENGTH = 0x05
ERR_DATA_LIMIT = 0x06
ERR_ACCESS = 0x07
ERR_ALERT = 0x80
ALERT_BIT = ERR_ALERT

# error number -> its name, then what it means (the words of a BusError)
STATUS_ERRORS = {
    ERR_RESULT_FAIL: "result fail (the servo could not process the instruction)",
    ERR_INSTRUCTION: "instruction error (undefined instruction, or action without reg write)",
    ERR_CRC: "CRC error (the servo received a corrupted packet)",
    ERR_DATA_RANGE: "data range error (value outside the allowed range)",
    ERR_DATA_LENGTH: "data length error (too short for the address)",
    ERR_DATA_LIMIT: "data limit error (value beyond a limit)",
    ERR_ACCESS: "access error (read-only address, or EEPROM write with torque on)",
}
ERROR_NAMES = {0: "no error"} | {
    code: words.split(" (")[0] for code, words in STATUS_ERRORS.items()
}

# Hardware Error Status (70) bits.
HW_INPUT_VOLTAGE = 0x01
HW_OVERHEATING = 0x04
HW_MOTOR_ENCODER = 0x08
HW_ELECTRICAL_SHOCK = 0x10
HW_OVERLOAD = 0x20

# bit -> (its name, the error in words for messages)
_HARDWARE_ERRORS = {
    HW_INPUT_VOLTAGE: ("input voltage", "input voltage out of range"),
    HW_OVERHEATING: ("overheating", "overheating"),
    HW_MOTOR_ENCODER: ("motor encoder", "motor encoder failure"),
    HW_ELECTRICAL_SHOCK: (
        "electrical shock",
        "electrical shock (short circuit or insufficient power)",
    ),
    HW_OVERLOAD: ("overload", "overload (the load exceeds the servo's torque)"),
}
HARDWARE_ERROR_NAMES = {bit: name for bit, (name, _) in _HARDWARE_ERRORS.items()}
# bit number (0-7) -> the error in words
HARDWARE_ERROR_BITS = {bit.bit_length() - 1: words for bit, (_, words) in _HARDWARE_ERRORS.items()}

# dynamixel-sdk's communication results other than COMM_SUCCESS, in words.
COMM_REASONS = {
    COMM_RX_TIMEOUT: "no reply (timeout)",
    COMM_RX_CORRUPT: "corrupt reply (bad CRC or truncated packet)",
    COMM_PORT_BUSY: "port busy",
    COMM_TX_FAIL: "could not transmit the packet",
    COMM_RX_FAIL: "no status packet received",
    COMM_TX_ERROR: "incorrect instruction packet",
    COMM_RX_WAITING: "still receiving",
    COMM_NOT_AVAILABLE: "not available in this protocol",
}


def hardware_error_words(bits: int) -> str:
    """A Hardware Error Status in words (every bit set, unknown ones in hex)."""
    words = [text for bit, text in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERROR_BITS)
    if unknown:
        words.append(f"unknown error bits 0x{unknown:02x}")
    return ", ".join(words) if words else "no error bits set"


def status_error_words(error: int) -> str:
    """A status packet's error byte in words (its error number, then the alert bit)."""
    code = error & ~ALERT_BIT
    parts = []
    if code:
        parts.append(STATUS_ERRORS.get(code, f"unknown status error {code}"))
    if error & ALERT_BIT:
        parts.append("hardware alert")
    return ", ".join(parts)


def comm_reason(result: int) -> str:
    """A dynamixel-sdk communication result in words."""
    return COMM_REASONS.get(result, f"communication error {result}")
