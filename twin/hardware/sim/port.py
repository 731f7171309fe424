"""A dynamixel-sdk PortHandler that keeps a simulated bus's virtual time.

On real hardware the SDK waits on the wall clock: a reply comes within the wire time, or the
packet times out. Against the simulator on a loaded machine that wait measures the machine,
not the protocol. This port handler reads the bus's :class:`VirtualClock` instead, and when it
would wait it asks the server where the wire stands:

- the server has not yet read all the host wrote, or sent bytes the host has not read:
  wait (on the wall clock, briefly) for the server thread;
- a reply is queued: move the clock on to the time it finishes on the wire (plus the
  adapter's latency) and let the server deliver it;
- nothing is coming: move the clock on to the SDK's timeout and report it.

Writes are in lockstep: writePort returns once the server has taken the bytes, so a test's
``clock.advance()`` after a Sync Write finds the servos already moving.

The bus's own cycle I/O (``send``, ``wait_for_bytes``, ``read_waiting``) keeps the same time:
a wait for replies moves the clock on to the next one, or to the deadline.

So every dynamixel-sdk call (ping, reads, sync reads, broadcast ping, timeouts of a servo that
does not answer) takes the same virtual time, and gives the same result, on every run.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable

from twin.hardware.dxl.port import BusPort

_WALL_LIMIT_S = 10.0  # a server that stops answering altogether: give up waiting for it


class SimPortHandler(BusPort):
    """PortHandler for a SimBusServer's device; ``loop`` is the server's serving loop. Its
    reply timeouts run on ``clock`` (default: the bus's clock); on a virtual clock, always
    the bus's, which this port moves on."""

    def __init__(
        self, port_name: str, latency_ms: float, loop, clock: Callable[[], float] | None = None
    ):
        if loop.virtual or clock is None:
            clock = loop.bus.clock  # the SDK's time is the bus's (a virtual one: this port's)
        super().__init__(port_name, latency_ms, clock)
        self._loop = loop
        self._clock = loop.bus.clock
        self._written = 0
        self._read = 0
        self._wall_start = 0.0
        if loop.virtual:
            loop.driven = True

    def writePort(self, packet):  # noqa: N802 (SDK's name)
        n = super().writePort(packet)
        self._sent(n)
        return n

    def send(self, packet: bytes) -> None:
        super().send(packet)
        self._sent(len(packet))

    def _sent(self, n: int) -> None:
        self._written += n
        if self._loop.virtual:
            # lockstep: the bytes are on the wire now, in virtual time; wait (on the wall)
            # until the server has taken them, so a clock.advance() after a sync write
            # finds the servos moving
            start = time.monotonic()
            while self._loop.wire_state()[0] < self._written:
                if time.monotonic() - start > _WALL_LIMIT_S:
                    break
                time.sleep(20e-6)

    def readPort(self, length):  # noqa: N802
        data = super().readPort(length)
        self._read += len(data)
        return data

    def read_waiting(self) -> bytes:
        data = super().read_waiting()
        self._read += len(data)
        return data

    def wait_for_bytes(self, deadline: float) -> bool:
        if not self._loop.virtual:
            return super().wait_for_bytes(deadline)
        fd = self.ser.fileno()
        start = time.monotonic()
        while not select.select([fd], [], [], 0.0)[0]:
            got, sent, due = self._loop.wire_state()
            if got < self._written or sent > self._read:
                # the server is still at work, or its bytes are on their way to us
                if time.monotonic() - start > _WALL_LIMIT_S:
                    return False
            elif due is not None and due <= deadline:
                self._clock.advance_to(due)  # the next reply has crossed the wire
                self._loop.wake()
            else:
                self._clock.advance_to(deadline + 1e-9)  # a silent wire until the deadline
                return False
            select.select([fd], [], [], 1e-3)  # (woken by the server's bytes)
        return True

    def clearPort(self):  # noqa: N802
        # read what is there instead of discarding it, so every byte sent is accounted for
        if self.is_open:
            while True:
                waiting = self.ser.in_waiting
                if not waiting:
                    break
                self._read += len(self.ser.read(waiting))

    def setupPort(self, cflag_baud):  # noqa: N802
        ok = super().setupPort(cflag_baud)
        _, sent, _ = self._loop.wire_state()
        self._read = max(self._read, sent)  # the new port dropped what was waiting
        return ok

    def setPacketTimeout(self, packet_length):  # noqa: N802
        super().setPacketTimeout(packet_length)
        self._wall_start = time.monotonic()

    def setPacketTimeoutMillis(self, msec):  # noqa: N802
        super().setPacketTimeoutMillis(msec)
        self._wall_start = time.monotonic()

    def isPacketTimeout(self):  # noqa: N802
        if not self._loop.virtual:
            return super().isPacketTimeout()
        deadline_s = (self.packet_start_time + self.packet_timeout) / 1000.0
        if self._clock() * 1000.0 - self.packet_start_time > self.packet_timeout:
            self.packet_timeout = 0
            return True
        got, sent, due = self._loop.wire_state()
        if got < self._written or sent > self._read:
            # the server is still at work, or its bytes are on their way to us
            if time.monotonic() - self._wall_start > _WALL_LIMIT_S:
                self.packet_timeout = 0
                return True
            time.sleep(50e-6)
            return False
        if due is not None and due <= deadline_s:
            self._clock.advance_to(due)
            self._loop.wake()
            time.sleep(50e-6)
            return False
        self._clock.advance_to(deadline_s + 1e-9)  # a silent wire until the timeout
        self.packet_timeout = 0
        return True
