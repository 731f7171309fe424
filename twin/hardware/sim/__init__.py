"""Simulated DYNAMIXEL Protocol 2.0 servo bus, served on a pseudo-terminal.

    with SimBusServer(make_bus((11, 12, 13, 14, 15))) as sim:   # in-process thread
        port = dynamixel_sdk.PortHandler(sim.device)              # like /dev/ttyUSB0
        sim.bus.move_by_hand(11, 100)                             # fault/physics hooks

    with SimBusProcess((11, 12, 13, 14, 15), baudrate=1_000_000, true_timing=True) as sim:
        ...  # same, in its own process (timing, benchmarks); sim.bus proxies SimBus calls

    clock = VirtualClock()                                        # deterministic tests:
    with SimBusServer(make_bus(clock=clock)) as sim:              # time moves by the bytes
        port = sim.port_handler()                                 # on the wire, and by
        clock.advance(0.5)                                        # clock.advance()
        DynamixelBus(sim.device, ..., port_factory=sim.port_factory)

``twin sim-bus`` (or ``python -m twin.hardware.sim``) serves one from the command line.
"""

from twin.hardware.dxl.control_table import (
    HARDWARE_ERROR_NAMES,
    HW_ELECTRICAL_SHOCK,
    HW_INPUT_VOLTAGE,
    HW_MOTOR_ENCODER,
    HW_OVERHEATING,
    HW_OVERLOAD,
    MODELS,
    ControlTableError,
    Item,
    ModelSpec,
    model_spec,
)
from twin.hardware.dxl.packet import CrcMismatch, Packet, PacketError, PacketParser
from twin.hardware.sim.bus import (
    DEFAULT_BAUDRATE,
    DEFAULT_IDS,
    DEFAULT_MODEL,
    Faults,
    Reply,
    SimBus,
    make_bus,
    make_bus_for_config,
)
from twin.hardware.sim.clock import VirtualClock
from twin.hardware.sim.server import SimBusProcess, SimBusServer
from twin.hardware.sim.serving import open_pty, wire_time
from twin.hardware.sim.servo import SimServo

__all__ = [
    "DEFAULT_BAUDRATE",
    "DEFAULT_IDS",
    "DEFAULT_MODEL",
    "HARDWARE_ERROR_NAMES",
    "HW_ELECTRICAL_SHOCK",
    "HW_INPUT_VOLTAGE",
    "HW_MOTOR_ENCODER",
    "HW_OVERHEATING",
    "HW_OVERLOAD",
    "MODELS",
    "ControlTableError",
    "CrcMismatch",
    "Faults",
    "Item",
    "ModelSpec",
    "Packet",
    "PacketError",
    "PacketParser",
    "Reply",
    "SimBus",
    "SimBusProcess",
    "SimBusServer",
    "SimServo",
    "VirtualClock",
    "make_bus",
    "make_bus_for_config",
    "model_spec",
    "open_pty",
    "wire_time",
]
