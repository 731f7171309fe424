"""The bus's serial port: dynamixel-sdk's PortHandler with the adapter's latency timer as a
setting, the clock its reply timeouts run on, and the control cycle's own I/O (whole packets
out, replies waited for without busy-waiting).

A bus makes its port with a port factory, ``factory(port_name, latency_ms)``: the one seam
for the clock its replies are timed by. The default is a BusPort on the wall clock; a
simulator serving a device from this process offers its own factory for that device
(:func:`serve_port`), whose ports keep the simulator's clock.
"""

from __future__ import annotations

import errno
import functools
import os
import select
import termios
import time
from collections.abc import Callable

import serial
from dynamixel_sdk import PortHandler

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct

# what a vanished device raises from inside the SDK's reads, writes and buffer flushes
IO_ERRORS = (serial.SerialException, OSError, termios.error)


class BusPort(PortHandler):
    """PortHandler with the adapter's latency timer as a setting (the SDK fixes 16 ms)
    and a monotonic clock for reply timeouts (or the one given: a simulator's, in tests)."""

    def __init__(self, port_name: str, latency_ms: float, clock: Callable[[], float] | None = None):
        super().__init__(port_name)
        self.latency_ms = float(latency_ms)
        self.clock = clock or time.perf_counter

    def setPacketTimeout(self, packet_length):  # noqa: N802 (SDK's name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def getCurrentTime(self):  # noqa: N802
        return self.clock() * 1000.0

    def getCFlagBaud(self, baudrate):  # noqa: N802
        # the SDK's list lacks 4.5 Mbps, which the X series and pyserial support
        return baudrate if baudrate in ct.BAUD_RATES else super().getCFlagBaud(baudrate)

    # the control cycle's own I/O: whole packets out, replies in without busy-waiting

    def send(self, packet: bytes) -> None:
        """Write a whole packet to the port now."""
        fd = self.ser.fileno()
        view = memoryview(packet)
        while view:
            try:
                view = view[os.write(fd, view) :]
            except BlockingIOError:
                select.select([], [fd], [], 0.01)  # the adapter's buffer is full

    def reply_deadline(self, reply_bytes: int) -> float:
        """When replies of ``reply_bytes`` on the wire to a request sent just now are late,
        in seconds of this port's clock (the SDK's packet timeout, latency included)."""
        self.setPacketTimeout(reply_bytes)
        return (self.packet_start_time + self.packet_timeout) / 1000.0

    def wait_for_bytes(self, deadline: float) -> bool:
        """Block until bytes wait to be read (True) or this port's clock passes ``deadline``
        (False). A reply clock that stands still while its simulator is behind keeps the
        wait going."""
        fd = self.ser.fileno()
        while True:
            left = deadline - self.clock()
            if select.select([fd], [], [], max(left, 0.0))[0]:
                return True
            if left <= 0.0:
                return False

    def read_waiting(self) -> bytes:
        """The bytes that have arrived (after wait_for_bytes said there are some)."""
        try:
            data = os.read(self.ser.fileno(), 4096)
        except BlockingIOError:
            return b""
        if not data:
            raise serial.SerialException("the port was readable but gave no data (unplugged?)")
        return data


PortFactory = Callable[[str, float], BusPort]  # (port name, latency timer ms) -> its port


def clocked_port_factory(clock: Callable[[], float]) -> PortFactory:
    """A port factory whose ports time replies by ``clock`` (e.g. a simulator's reply clock)."""
    return functools.partial(BusPort, clock=clock)


# device -> the port factory of a simulator serving it from this process
_SERVED: dict[str, PortFactory] = {}


def serve_port(device: str, factory: PortFactory) -> None:
    """A simulator in this process serves ``device``: buses on it get their ports from
    ``factory`` (unless given a factory of their own)."""
    _SERVED[device] = factory


def withdraw_port(device: str) -> None:
    """The simulator serving ``device`` is gone."""
    _SERVED.pop(device, None)


def served_port_factory(device: str) -> PortFactory | None:
    """The port factory of a simulator serving ``device`` from this process, if any."""
    return _SERVED.get(device)


def open_error(port_name: str, exc: Exception) -> HardwareError:
    """Why a port did not open, in words a user can act on (from the errno inside ``exc``)."""
    code = None
    cause: BaseException | None = exc
    while cause is not None and code is None:  # pyserial wraps termios errors
        code = getattr(cause, "errno", None)
        if code is None and cause.args and isinstance(cause.args[0], int):
            code = cause.args[0]
        cause = cause.__cause__ or cause.__context__
    if code == errno.ENOENT:
        return HardwareError(
            f"port {port_name}: no such device. Is the USB adapter (U2D2) plugged in? "
            "List ports with `ls /dev/ttyUSB* /dev/ttyACM*`, or use --sim for the "
            "simulated bus."
        )
    if code in (errno.EACCES, errno.EPERM):
        return HardwareError(
            f"port {port_name}: permission denied. Add yourself to the group that "
            f"owns it (`sudo usermod -aG dialout $USER`, then log in again), or check "
            f"`ls -l {port_name}`."
        )
    if code == errno.EBUSY:
        return HardwareError(f"port {port_name}: busy; another program has it open")
    if code == errno.ENOTTY:
        return HardwareError(
            f"port {port_name}: not a serial device (a plain file?). Name the USB "
            "adapter's device, e.g. /dev/ttyUSB0, or use --sim for the simulated bus."
        )
    if code == errno.EISDIR:
        return HardwareError(f"port {port_name}: is a directory, not a serial device")
    return HardwareError(f"port {port_name}: cannot open: {exc}")
