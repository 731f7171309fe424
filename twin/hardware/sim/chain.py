"""A chain of simulated servos on one Protocol 2.0 bus: which of them hear a packet, and the
status packets they answer with.

A servo hears the host only while it is plugged in, not rebooting, set to the host's baud
rate and speaking Protocol 2.0; a packet reaches it by its ID, by broadcast, or (for the
writes, Action and Reboot) by its Secondary ID, which never answers.
"""

from __future__ import annotations

from dataclasses import dataclass

from twin.errors import HardwareError
from twin.hardware.dxl import packet as p
from twin.hardware.sim.servo import SimServo


@dataclass
class Reply:
    """Bytes one servo (or the chain, for fast reads) sends, after ``gap_s`` of silence.

    ``gap_s`` is the Return Delay Time (honoured by true-timing servers only);
    ``extra_delay_s`` is an injected delay, honoured always."""

    data: bytes
    gap_s: float = 0.0
    extra_delay_s: float = 0.0


class Chain:
    """The servos sharing a bus whose host talks at ``baudrate`` bits per second."""

    def __init__(self, baudrate: int):
        self.baudrate = int(baudrate)
        self.servos: list[SimServo] = []

    def servo(self, servo_id: int) -> SimServo:
        for s in self.servos:
            if s.id == servo_id:
                return s
        raise HardwareError(
            f"simulated bus has no servo with id {servo_id}; ids: {self.ids or 'none'}"
        )

    @property
    def ids(self) -> list[int]:
        return sorted(s.id for s in self.servos)

    def responsive(self, now: float) -> dict[int, SimServo]:
        """The servos that hear the host now, by ID (the first of two with one ID)."""
        out: dict[int, SimServo] = {}
        for s in self.servos:
            if s.plugged and not s.busy(now) and s.baudrate == self.baudrate:
                if s.speaks_protocol_2:
                    out.setdefault(s.id, s)
        return out

    def secondary(self, servo_id: int, now: float) -> list[SimServo]:
        """Servos that take packets for ``servo_id`` as their Secondary ID (they never answer)."""
        if servo_id > p.MAX_ID:
            return []
        return [
            s
            for s in self.servos
            if s.plugged and not s.busy(now) and s.baudrate == self.baudrate
            and s.secondary_id == servo_id and s.id != servo_id
        ]  # fmt: skip

    def targets(self, packet: p.Packet, now: float) -> list[SimServo]:
        """The servos that carry out ``packet``."""
        live = self.responsive(now)
        if packet.id == p.BROADCAST_ID:
            return [live[i] for i in sorted(live)]
        s = live.get(packet.id)
        out = [s] if s is not None else []
        if packet.instruction in (p.WRITE, p.REG_WRITE, p.ACTION, p.REBOOT):
            out += self.secondary(packet.id, now)
        return out

    @staticmethod
    def status(servo: SimServo, error: int = 0, params: bytes = b"") -> Reply:
        return Reply(
            p.encode_status(servo.id, servo.status_error(error), params), servo.return_delay_s
        )

    @staticmethod
    def unicast_reply(
        packet: p.Packet, servo: SimServo, error: int, level: int = 2, sender: int = -1
    ) -> list[Reply]:
        """The status of a unicast instruction. ``sender`` is the id the servo answers with
        when it is not its present one (a write to ID answers with the old ID)."""
        sender = servo.id if sender < 0 else sender
        if packet.id == p.BROADCAST_ID or servo.status_return_level < level:
            return []
        if sender != packet.id:  # addressed through its Secondary ID: no status packet
            return []
        return [Reply(p.encode_status(sender, error), servo.return_delay_s)]
