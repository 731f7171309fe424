"""The simulated servo behaves as the e-Manual says where a client meets it, through the real
dynamixel-sdk on a pseudo-terminal, on a virtual clock (same numbers on a loaded machine).

The sequences are what set-up tools do with a new arm: scan every rate, change an ID, change
the baud rate and follow it, factory reset, calibration registers."""

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, PacketHandler

from twin.hardware.dxl import control_table as ct
from twin.hardware.sim import SimBusServer, make_bus
from twin.hardware.sim.clock import VirtualClock

PH = PacketHandler(2.0)
# every rate dynamixel-sdk's port handler can set (what scanning tools try)
SDK_RATES = [
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1_000_000,
    1_152_000,
    2_000_000,
    2_500_000,
    3_000_000,
    3_500_000,
    4_000_000,
]
A = {name: item.address for name, item in ct.ITEM.items()}


@pytest.fixture
def sim():
    clock = VirtualClock()
    bus = make_bus((1, 2), baudrate=57_600, clock=clock)
    bus.servo(2).set("Baud Rate", 3)  # servo 2 already moved to 1 Mbps
    with SimBusServer(bus) as server:
        port = server.port_handler()
        assert port.openPort()
        yield server, port
        port.closePort()


def scan(port, rates):
    found = {}
    for rate in rates:
        assert port.setBaudRate(rate)
        replies, result = PH.broadcastPing(port)
        if result == COMM_SUCCESS and replies:
            found[rate] = sorted(replies)
    return found


def test_servos_answer_only_at_their_own_baud_rate(sim):
    server, port = sim
    assert scan(port, SDK_RATES) == {57_600: [1], 1_000_000: [2]}
    # a wrong rate is silence, not an answer: the ping times out after the SDK's timeout
    assert port.setBaudRate(115_200)
    t0 = server.clock()
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert server.clock() - t0 == pytest.approx(0.034, abs=0.002)  # 2 × 16 ms latency + 2 ms


def test_id_change_answers_with_the_old_id(sim):
    server, port = sim
    assert port.setBaudRate(57_600)
    # the SDK accepts the status only because it carries the id it wrote to
    assert PH.write1ByteTxRx(port, 1, A["ID"], 7) == (COMM_SUCCESS, 0)
    assert PH.ping(port, 7)[1:] == (COMM_SUCCESS, 0)
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT


def test_baud_change_is_followed_by_the_host_and_factory_reset_returns_to_57600(sim):
    server, port = sim
    assert port.setBaudRate(57_600)
    assert PH.write1ByteTxRx(port, 1, A["Baud Rate"], 4) == (COMM_SUCCESS, 0)  # 2 Mbps
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT  # the servo moved on
    assert port.setBaudRate(2_000_000)
    assert PH.ping(port, 1) == (1020, COMM_SUCCESS, 0)
    # factory reset (all but the ID): back to 57,600 bps; the host must follow again
    assert PH.factoryReset(port, 1, 0x01) == (COMM_SUCCESS, 0)
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT
    server.clock.advance(1.0)  # the servo restarts
    assert port.setBaudRate(57_600)
    assert PH.ping(port, 1) == (1020, COMM_SUCCESS, 0)
    assert PH.read1ByteTxRx(port, 1, A["Baud Rate"])[:2] == (1, COMM_SUCCESS)


def test_secondary_id_takes_writes_without_answering(sim):
    server, port = sim
    assert port.setBaudRate(1_000_000)
    assert PH.write1ByteTxRx(port, 2, A["Secondary ID"], 100) == (COMM_SUCCESS, 0)
    # a write to the Secondary ID reaches the servo, which sends no status packet
    assert PH.write1ByteTxRx(port, 100, A["LED"], 1)[0] == COMM_RX_TIMEOUT
    assert PH.read1ByteTxRx(port, 2, A["LED"])[:2] == (1, COMM_SUCCESS)


def test_the_virtual_clock_moves_by_the_bytes_on_the_wire(sim):
    server, port = sim
    assert port.setBaudRate(1_000_000)
    t0 = server.clock()
    assert PH.ping(port, 2) == (1020, COMM_SUCCESS, 0)
    # 10 request bytes + Return Delay 250 × 2 µs + 14 reply bytes at 1 Mbps, 10 bits a byte
    assert server.clock() - t0 == pytest.approx(10e-5 + 500e-6 + 14e-5, abs=1e-9)


def test_adapter_latency_timer_holds_replies():
    """A U2D2 at its default 16 ms latency timer holds every reply up to 16 ms."""
    clock = VirtualClock()
    bus = make_bus((1, 2, 3), baudrate=1_000_000, clock=clock, return_delay=0)
    with SimBusServer(bus, latency_s=0.016) as server:
        port = server.port_handler(latency_ms=16)
        assert port.openPort() and port.setBaudRate(1_000_000)
        t0 = clock()
        assert PH.ping(port, 1) == (1020, COMM_SUCCESS, 0)
        assert clock() - t0 == pytest.approx(0.016 + 10e-5, abs=1e-6)
        # three replies of a broadcast ping leave the adapter together, 16 ms after the first
        t0 = clock()
        replies, result = PH.broadcastPing(port)
        assert result == COMM_SUCCESS and sorted(replies) == [1, 2, 3]
        port.closePort()


@pytest.fixture
def arm():
    """One XM430-W350 at 1 Mbps on the virtual clock, opened through dynamixel-sdk."""
    clock = VirtualClock()
    with SimBusServer(make_bus((1,), baudrate=1_000_000, clock=clock)) as server:
        port = server.port_handler()
        assert port.openPort() and port.setBaudRate(1_000_000)
        yield server, port
        port.closePort()


def w(port, address, value, size):
    fn = {1: PH.write1ByteTxRx, 2: PH.write2ByteTxRx, 4: PH.write4ByteTxRx}[size]
    return fn(port, 1, address, value & ((1 << (8 * size)) - 1))


def r(port, address, size, signed=False):
    fn = {1: PH.read1ByteTxRx, 2: PH.read2ByteTxRx, 4: PH.read4ByteTxRx}[size]
    value, result, error = fn(port, 1, address)
    assert result == COMM_SUCCESS, result
    if signed and value >= 1 << (8 * size - 1):
        value -= 1 << (8 * size)
    return value, error


def test_indirect_address_maps_present_position_and_goal(arm):
    server, port = arm
    # Indirect Address 1..4 -> Present Position (132..135), 5..8 -> Goal Position (116..119)
    for k in range(4):
        assert w(port, 168 + 2 * k, 132 + k, 2) == (COMM_SUCCESS, 0)
        assert w(port, 176 + 2 * k, 116 + k, 2) == (COMM_SUCCESS, 0)
    server.bus.set_position(1, 1234)
    assert r(port, 224, 4) == (1234, 0)  # Indirect Data 1..4
    assert w(port, A["Torque Enable"], 1, 1) == (COMM_SUCCESS, 0)
    assert w(port, 228, 3000, 4) == (COMM_SUCCESS, 0)  # Goal Position through Data 5..8
    assert r(port, A["Goal Position"], 4) == (3000, 0)
    server.clock.advance(1.0)
    assert r(port, 224, 4) == (3000, 0)
    assert w(port, 168, 20, 2)[1] == 4  # an Indirect Address below 64: data range error


def test_bus_watchdog_stops_the_servo_and_refuses_goals_until_cleared(arm):
    server, port = arm
    assert w(port, A["Operating Mode"], 1, 1) == (COMM_SUCCESS, 0)  # velocity
    assert w(port, A["Torque Enable"], 1, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Bus Watchdog"], 5, 1) == (COMM_SUCCESS, 0)  # 100 ms
    assert w(port, A["Goal Velocity"], 100, 4) == (COMM_SUCCESS, 0)
    server.clock.advance(0.09)
    assert r(port, A["Present Velocity"], 4, True)[0] > 20  # moving; each packet restarts it
    server.clock.advance(0.09)
    assert r(port, A["Bus Watchdog"], 1, True)[0] == 5
    server.clock.advance(0.5)  # the host went quiet
    assert r(port, A["Bus Watchdog"], 1, True)[0] == -1
    assert r(port, A["Present Velocity"], 4, True)[0] == 0
    assert r(port, A["Torque Enable"], 1)[0] == 1  # stopped, torque still on
    assert w(port, A["Goal Velocity"], 100, 4) == (COMM_SUCCESS, 4)  # data range error
    assert w(port, A["Bus Watchdog"], 0, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Goal Velocity"], 100, 4) == (COMM_SUCCESS, 0)


def test_calibration_registers_homing_offset_and_drive_mode(arm):
    """What a calibration does: Homing Offset and the reverse bit, in extended mode."""
    server, port = arm
    assert r(port, A["Present Position"], 4)[0] == 2048
    assert w(port, A["Homing Offset"], 1_044_480, 4) == (COMM_SUCCESS, 4)  # beyond ±1,044,479
    assert w(port, A["Homing Offset"], -1000, 4) == (COMM_SUCCESS, 0)
    assert r(port, A["Present Position"], 4, True)[0] == 1048
    # position mode ignores an offset beyond ±1024; extended position mode applies it
    assert w(port, A["Homing Offset"], -2000, 4) == (COMM_SUCCESS, 0)
    assert r(port, A["Present Position"], 4, True)[0] == 2048
    assert w(port, A["Operating Mode"], 4, 1) == (COMM_SUCCESS, 0)
    assert r(port, A["Present Position"], 4, True)[0] == 48
    assert w(port, A["Drive Mode"], 1, 1) == (COMM_SUCCESS, 0)  # reverse: the sign flips
    assert r(port, A["Present Position"], 4, True)[0] == 2 * -2000 - 48
    assert w(port, A["Torque Enable"], 1, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Homing Offset"], 0, 4) == (COMM_SUCCESS, 7)  # EEPROM: torque is on


def test_leaving_extended_mode_wraps_present_position_to_one_turn(arm):
    server, port = arm
    assert w(port, A["Operating Mode"], 4, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Torque Enable"], 1, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Goal Position"], 5000, 4) == (COMM_SUCCESS, 0)
    server.clock.advance(2.0)
    assert r(port, A["Present Position"], 4)[0] == 5000
    assert w(port, A["Torque Enable"], 0, 1) == (COMM_SUCCESS, 0)
    assert w(port, A["Operating Mode"], 3, 1) == (COMM_SUCCESS, 0)
    assert r(port, A["Present Position"], 4)[0] == 5000 - 4096


def test_drive_mode_bit_3_turns_torque_on_with_a_goal(arm):
    server, port = arm
    assert w(port, A["Drive Mode"], 0x08, 1) == (COMM_SUCCESS, 0)
    assert r(port, A["Torque Enable"], 1)[0] == 0
    assert w(port, A["Goal Position"], 3000, 4) == (COMM_SUCCESS, 0)
    assert r(port, A["Torque Enable"], 1)[0] == 1
    server.clock.advance(1.0)
    assert r(port, A["Present Position"], 4)[0] == 3000


def test_startup_configuration_and_protocol_type(arm):
    server, port = arm
    assert w(port, A["Startup Configuration"], 1, 1) == (COMM_SUCCESS, 0)  # torque on at boot
    assert PH.reboot(port, 1) == (COMM_SUCCESS, 0)
    server.clock.advance(1.0)
    assert r(port, A["Torque Enable"], 1)[0] == 1
    assert w(port, A["Torque Enable"], 0, 1) == (COMM_SUCCESS, 0)
    # Protocol Type 1: the servo now speaks Protocol 1.0, and no longer answers 2.0 packets
    assert w(port, A["Protocol Type"], 1, 1) == (COMM_SUCCESS, 0)
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT


def test_twin_scan_all_rates_finds_a_servo_at_another_rate():
    """After a factory reset the servo listens at 57,600 bps as ID 1: scan --all-rates finds
    it there (and only there), and says the config expects another rate."""
    import subprocess
    import sys

    sim = subprocess.Popen(
        [sys.executable, "-m", "twin", "sim-bus", "--ids", "1", "--baud", "57600",
         "--no-timing", "--duration", "60"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        sim.stdout.readline()
        device = sim.stdout.readline().strip()
        r = subprocess.run(
            [sys.executable, "-m", "twin", "scan", "--port", device, "--all-rates", "--ids", "1"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        sim.kill()
        sim.wait()
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines()[2:]]
    assert rows == [["57600", "1", "XM430-W350", "1020", "46", "-"]], r.stdout
    assert r.stderr.count("scanning") == len(ct.BAUD_RATES)


def test_control_table_backup_and_ram_restore_at_startup(arm):
    server, port = arm

    def backup(option):
        packet = [0] * 7 + [0x20, option, *b"CTRL"] + [0, 0]
        packet[4], packet[5], packet[6] = 1, 8, 0  # id, length
        _, result, error = PH.txRxPacket(port, packet)
        return result, error

    assert r(port, A["Backup Ready"], 1)[0] == 0
    assert w(port, A["Position P Gain"], 1234, 2) == (COMM_SUCCESS, 0)
    assert backup(1) == (COMM_SUCCESS, 0)
    assert r(port, A["Backup Ready"], 1)[0] == 1
    assert PH.reboot(port, 1) == (COMM_SUCCESS, 0)
    server.clock.advance(1.0)
    assert r(port, A["Position P Gain"], 2)[0] == 800  # RAM back to its defaults
    assert backup(2) == (COMM_SUCCESS, 0)  # restored by the instruction
    assert r(port, A["Position P Gain"], 2)[0] == 1234
    # Startup Configuration bit 1: the backup is restored at every boot
    assert w(port, A["Startup Configuration"], 2, 1) == (COMM_SUCCESS, 0)
    assert PH.reboot(port, 1) == (COMM_SUCCESS, 0)
    server.clock.advance(1.0)
    assert r(port, A["Position P Gain"], 2)[0] == 1234
    assert w(port, A["Torque Enable"], 1, 1) == (COMM_SUCCESS, 0)
    assert backup(1) == (COMM_SUCCESS, 7)  # only with torque off: access error
