"""A chain of simulated servos answering Protocol 2.0 instruction packets, with fault injection.

:meth:`SimBus.handle` takes one decoded packet and returns the replies the chain puts on the
wire, each with the silence before it (the servo's Return Delay Time) so a server can time
them true to the baud rate. Faults (dropped requests, corrupted or delayed replies, garbage,
unplugged servos, a dead bus) use a seeded random generator and are deterministic.
"""

from __future__ import annotations

import functools
import random
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass

from twin.errors import HardwareError
from twin.hardware.dxl import control_table as ct
from twin.hardware.dxl import packet as p
from twin.hardware.sim.servo import Clock, SimServo

DEFAULT_IDS = (11, 12, 13, 14, 15)  # the OpenMANIPULATOR-X
DEFAULT_MODEL = "XM430-W350"
DEFAULT_BAUDRATE = 1_000_000
_FIRMWARE = ct.ITEM["Firmware Version"].address


@dataclass
class Reply:
    """Bytes one servo (or the chain, for fast reads) sends, after ``gap_s`` of silence.

    ``gap_s`` is the Return Delay Time (honoured by true-timing servers only);
    ``extra_delay_s`` is an injected delay, honoured always."""

    data: bytes
    gap_s: float = 0.0
    extra_delay_s: float = 0.0


@dataclass
class Faults:
    """Fault injection settings; counts are consumed as packets pass."""

    drop_rate: float = 0.0  # probability an instruction packet is lost before any servo sees it
    drop_next: int = 0
    corrupt_rate: float = 0.0  # probability a reply's CRC is damaged
    corrupt_next: int = 0
    corrupt_at: int = -1  # the byte of a reply that is damaged (-1: the last, its CRC)
    delay_s: float = 0.0  # added before replies
    delay_next: int = -1  # replies still to delay; -1 = all while delay_s > 0
    garbage_next: int = 0  # replies preceded by noise bytes
    garbage: bytes = b"\x00\x55\xff\x13\xfd"


def _locked(method):
    """Run a SimBus method under the bus lock (a server thread handles packets meanwhile)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self.lock:
            return method(self, *args, **kwargs)

    return wrapper


class SimBus:
    """Servos sharing one Protocol 2.0 bus; the host talks at ``baudrate`` bits per second.

    A servo hears the host only while its own Baud Rate item selects the host's rate, as on
    a real bus: after a baud change or a factory reset (57,600) the host must follow it.
    A server on a pseudo-terminal sets ``baudrate`` from the terminal's speed before every
    packet; in-process callers set it with :meth:`set_host_baudrate`.

    Its public methods take ``lock``, so tests may call them while a server thread serves
    the bus; reach into ``servo(id)`` directly only while no transaction is running."""

    def __init__(
        self,
        servos: Iterable[SimServo] = (),
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        seed: int = 0,
        clock: Clock | None = None,
    ):
        self.baudrate = int(baudrate)
        self.lock = threading.RLock()
        self.clock = clock or time.perf_counter
        self.servos: list[SimServo] = []
        self.connected = True
        self.faults = Faults()
        self.rng = random.Random(seed)
        self.log_instructions = False
        self.instructions: list[p.Packet] = []
        # and, once heard, each instruction by name ("sync read": 3, "fast sync read": 40, ...)
        self.counts: dict[str, int] = {"packets": 0, "dropped": 0, "crc_errors": 0, "replies": 0}
        for servo in servos:
            self.add(servo)

    # ------------------------------------------------------------------ servos
    @_locked
    def add(self, servo: SimServo) -> SimServo:
        servo.clock = self.clock
        self.servos.append(servo)
        return servo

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

    def _responsive(self, now: float) -> dict[int, SimServo]:
        out: dict[int, SimServo] = {}
        for s in self.servos:
            if s.plugged and not s.busy(now) and s.baudrate == self.baudrate:
                if s.speaks_protocol_2:
                    out.setdefault(s.id, s)
        return out

    def _secondary(self, servo_id: int, now: float) -> list[SimServo]:
        """Servos that take packets for ``servo_id`` as their Secondary ID (they never answer)."""
        if servo_id > p.MAX_ID:
            return []
        return [
            s
            for s in self.servos
            if s.plugged and not s.busy(now) and s.baudrate == self.baudrate
            and s.secondary_id == servo_id and s.id != servo_id
        ]  # fmt: skip

    @_locked
    def set_host_baudrate(self, baudrate: int) -> None:
        """The rate the host talks at (what a pty server reads from the terminal)."""
        self.baudrate = int(baudrate)

    # convenience forwards (also reachable through a SimBusProcess proxy)
    @_locked
    def get(self, servo_id: int, name: str) -> int:
        return self.servo(servo_id).get(name)

    @_locked
    def set(self, servo_id: int, name: str, value: int) -> None:
        self.servo(servo_id).set(name, value)

    @_locked
    def position(self, servo_id: int) -> float:
        return self.servo(servo_id).position

    @_locked
    def positions(self) -> dict[int, float]:
        return {s.id: s.position for s in self.servos}

    @_locked
    def move_by_hand(self, servo_id: int, ticks: float) -> None:
        self.servo(servo_id).move_by_hand(ticks)

    @_locked
    def set_position(self, servo_id: int, ticks: float) -> None:
        self.servo(servo_id).set_position(ticks)

    @_locked
    def set_hardware_error(self, servo_id: int, bits: int) -> None:
        self.servo(servo_id).set_hardware_error(bits)

    @_locked
    def set_input_voltage(self, servo_id: int, volts: float) -> None:
        self.servo(servo_id).set_input_voltage(volts)

    @_locked
    def set_temperature(self, servo_id: int, celsius: float) -> None:
        self.servo(servo_id).set_temperature(celsius)

    @_locked
    def set_load(
        self, servo_id: int, torque_nm: float | None = None, inertia: float | None = None
    ) -> None:
        """An outside load on a servo's horn: a constant torque (N·m) and/or an inertia
        (kg·m²). A torque beyond the stall torque stalls it: it heats, then overloads."""
        self.servo(servo_id).set_load(torque_nm, inertia)

    # ------------------------------------------------------------------ faults
    @_locked
    def unplug(self, servo_id: int) -> None:
        """The servo stops answering (cable pulled)."""
        self.servo(servo_id).plugged = False

    @_locked
    def plug(self, servo_id: int) -> None:
        """Reconnect the servo; it keeps its state (a pulled data line, not power)."""
        self.servo(servo_id).plugged = True

    @_locked
    def unplug_all(self) -> None:
        """Nothing on the bus answers."""
        self.connected = False

    @_locked
    def plug_all(self) -> None:
        self.connected = True

    @_locked
    def drop_requests(self, count: int = 0, rate: float | None = None) -> None:
        """Lose the next ``count`` instruction packets, and/or each with probability ``rate``."""
        self.faults.drop_next = count
        if rate is not None:
            self.faults.drop_rate = rate

    @_locked
    def corrupt_replies(self, count: int = 0, rate: float | None = None, at: int = -1) -> None:
        """Damage the CRC of the next ``count`` replies, and/or each with probability ``rate``;
        ``at`` is the byte damaged, counted from the reply's first (-1: its last, the CRC)."""
        self.faults.corrupt_next = count
        self.faults.corrupt_at = at
        if rate is not None:
            self.faults.corrupt_rate = rate

    @_locked
    def delay_replies(self, seconds: float, count: int = -1) -> None:
        """Hold replies back ``seconds`` (the next ``count`` of them; -1 = until cleared)."""
        self.faults.delay_s = seconds
        self.faults.delay_next = count

    @_locked
    def garbage_before_replies(self, count: int = 1, noise: bytes | None = None) -> None:
        """Put noise bytes on the wire before the next ``count`` replies."""
        self.faults.garbage_next = count
        if noise is not None:
            self.faults.garbage = bytes(noise)

    @_locked
    def clear_faults(self) -> None:
        self.faults = Faults()
        self.connected = True
        for s in self.servos:
            s.plugged = True

    def _finish(self, replies: list[Reply]) -> list[Reply]:
        f = self.faults
        for r in replies:
            self.counts["replies"] += 1
            if f.corrupt_next > 0 or (f.corrupt_rate and self.rng.random() < f.corrupt_rate):
                if f.corrupt_next > 0:
                    f.corrupt_next -= 1
                k = f.corrupt_at % len(r.data)
                r.data = r.data[:k] + bytes((r.data[k] ^ 0xFF,)) + r.data[k + 1 :]
            if f.delay_s > 0 and f.delay_next != 0:
                r.extra_delay_s += f.delay_s
                if f.delay_next > 0:
                    f.delay_next -= 1
            if f.garbage_next > 0:
                f.garbage_next -= 1
                r.data = f.garbage + r.data
        return replies

    # ------------------------------------------------------------------ protocol
    @_locked
    def handle(self, item: p.Packet | p.CrcMismatch, now: float | None = None) -> list[Reply]:
        """Replies of the chain to one parsed item (a Packet, or a CrcMismatch)."""
        now = self.clock() if now is None else now
        if not self.connected:
            return []
        if isinstance(item, p.CrcMismatch):
            self.counts["crc_errors"] += 1
            servo = self._responsive(now).get(item.packet_id)
            if servo is None or item.packet_id == p.BROADCAST_ID:
                return []
            return self._finish([self._status(servo, p.ERR_CRC)])
        packet = item
        if packet.is_status:
            return []  # another device's status packet
        self.counts["packets"] += 1
        f = self.faults
        if f.drop_next > 0:
            f.drop_next -= 1
            self.counts["dropped"] += 1
            return []
        if f.drop_rate and self.rng.random() < f.drop_rate:
            self.counts["dropped"] += 1
            return []
        if self.log_instructions:
            self.instructions.append(packet)
        name = p.INSTRUCTION_NAMES.get(
            packet.instruction, f"instruction 0x{packet.instruction:02x}"
        )
        self.counts[name] = self.counts.get(name, 0) + 1
        for s in self._responsive(now).values():
            if packet.id in (p.BROADCAST_ID, s.id, s.secondary_id):
                s.heard(now)
        handler = _HANDLERS.get(packet.instruction)
        if handler is None:
            servo = self._responsive(now).get(packet.id)
            if servo is None:
                return []
            return self._finish([self._status(servo, p.ERR_INSTRUCTION)])
        return self._finish(handler(self, packet, now))

    def _status(self, servo: SimServo, error: int = 0, params: bytes = b"") -> Reply:
        return Reply(
            p.encode_status(servo.id, servo.status_error(error), params), servo.return_delay_s
        )

    def _targets(self, packet: p.Packet, now: float) -> list[SimServo]:
        live = self._responsive(now)
        if packet.id == p.BROADCAST_ID:
            return [live[i] for i in sorted(live)]
        s = live.get(packet.id)
        out = [s] if s is not None else []
        if packet.instruction in (p.WRITE, p.REG_WRITE, p.ACTION, p.REBOOT):
            out += self._secondary(packet.id, now)
        return out

    def _unicast_reply(
        self, packet: p.Packet, servo: SimServo, error: int, level: int = 2, sender: int = -1
    ):
        """The status of a unicast instruction. ``sender`` is the id the servo answers with
        when it is not its present one (a write to ID answers with the old ID)."""
        sender = servo.id if sender < 0 else sender
        if packet.id == p.BROADCAST_ID or servo.status_return_level < level:
            return []
        if sender != packet.id:  # addressed through its Secondary ID: no status packet
            return []
        return [Reply(p.encode_status(sender, error), servo.return_delay_s)]

    def _ping(self, packet: p.Packet, now: float) -> list[Reply]:
        out = []
        for s in self._targets(packet, now):
            params = bytes((s.model_number & 0xFF, s.model_number >> 8, s.table[_FIRMWARE]))
            out.append(self._status(s, 0, params))
        return out

    def _read(self, packet: p.Packet, now: float) -> list[Reply]:
        if packet.id == p.BROADCAST_ID:
            return []
        targets = self._targets(packet, now)
        if not targets:
            return []
        s = targets[0]
        if s.status_return_level < 1:
            return []
        if len(packet.params) != 4:
            return [self._status(s, p.ERR_INSTRUCTION)]
        address = packet.params[0] | packet.params[1] << 8
        length = packet.params[2] | packet.params[3] << 8
        err, data = s.read(address, length, now)
        return [self._status(s, err, data)]

    def _write(self, packet: p.Packet, now: float) -> list[Reply]:
        out = []
        for s in self._targets(packet, now):
            sender = s.id
            if len(packet.params) < 3:
                err = s.status_error(p.ERR_INSTRUCTION)
            else:
                address = packet.params[0] | packet.params[1] << 8
                if packet.instruction == p.WRITE:
                    err = s.write(address, packet.params[2:], now)
                else:
                    err = s.reg_write(address, packet.params[2:], now)
            out += self._unicast_reply(packet, s, err, sender=sender)
        return out

    def _action(self, packet: p.Packet, now: float) -> list[Reply]:
        out = []
        for s in self._targets(packet, now):
            sender = s.id
            err = s.action(now)
            if packet.id == p.BROADCAST_ID and err & 0x7F == p.ERR_INSTRUCTION:
                continue
            out += self._unicast_reply(packet, s, err, sender=sender)
        return out

    def _reboot(self, packet: p.Packet, now: float) -> list[Reply]:
        out = []
        for s in self._targets(packet, now):
            out += self._unicast_reply(packet, s, s.status_error())
            s.reboot(now)
        return out

    def _factory_reset(self, packet: p.Packet, now: float) -> list[Reply]:
        option = packet.params[0] if packet.params else 0xFF
        if packet.id == p.BROADCAST_ID and option == 0xFF:
            return []  # the servos refuse a broadcast reset-all (it would set every ID to 1)
        out = []
        for s in self._targets(packet, now):
            err = s.factory_reset(option, now)
            out += self._unicast_reply(packet, s, err)
            if err & 0x7F == 0:
                s.apply_factory_reset(option, now)
        return out

    def _clear(self, packet: p.Packet, now: float) -> list[Reply]:
        out = []
        for s in self._targets(packet, now):
            if packet.params[:1] == b"\x01" and packet.params[1:5] == b"\x44\x58\x4c\x22":
                if s.velocity != 0:
                    err = s.status_error(p.ERR_RESULT_FAIL)
                else:
                    s.set_position(s.position % ct.TICKS_PER_REV)
                    err = s.status_error()
            else:
                err = s.status_error(p.ERR_DATA_RANGE)
            out += self._unicast_reply(packet, s, err)
        return out

    def _sync_read(self, packet: p.Packet, now: float) -> list[Reply]:
        if packet.id != p.BROADCAST_ID or len(packet.params) < 5:
            return []
        address = packet.params[0] | packet.params[1] << 8
        length = packet.params[2] | packet.params[3] << 8
        return self._read_many([(i, address, length) for i in packet.params[4:]], now, fast=False)

    def _fast_sync_read(self, packet: p.Packet, now: float) -> list[Reply]:
        if packet.id != p.BROADCAST_ID or len(packet.params) < 5:
            return []
        address = packet.params[0] | packet.params[1] << 8
        length = packet.params[2] | packet.params[3] << 8
        return self._read_many([(i, address, length) for i in packet.params[4:]], now, fast=True)

    def _bulk_read(self, packet: p.Packet, now: float) -> list[Reply]:
        if packet.id != p.BROADCAST_ID or not packet.params or len(packet.params) % 5:
            return []
        prm = packet.params
        items = [
            (prm[k], prm[k + 1] | prm[k + 2] << 8, prm[k + 3] | prm[k + 4] << 8)
            for k in range(0, len(prm), 5)
        ]
        return self._read_many(items, now, fast=packet.instruction == p.FAST_BULK_READ)

    def _read_many(self, items, now: float, fast: bool) -> list[Reply]:
        live = self._responsive(now)
        if not fast:
            out = []
            for servo_id, address, length in items:
                s = live.get(servo_id)
                if s is None or s.status_return_level < 1:
                    continue
                err, data = s.read(address, length, now)
                out.append(self._status(s, err, data))
            return out
        # fast read: the chain answers with one packet; a silent servo (or one whose firmware
        # does not know the instruction: it ignores a broadcast) breaks the chain
        parts = []
        gap = None
        for servo_id, address, length in items:
            s = live.get(servo_id)
            if s is None or s.status_return_level < 1 or not s.speaks_fast_read:
                return []
            err, data = s.read(address, length, now)
            if err:
                data = bytes(length)
            parts.append((s, s.status_error(err), data))
            if gap is None:
                gap = s.return_delay_s
        body_len = 1 + sum(len(d) + 4 for _, _, d in parts)
        buf = bytearray(
            p.HEADER + bytes((p.BROADCAST_ID, body_len & 0xFF, body_len >> 8, p.STATUS))
        )
        for s, err, data in parts:
            buf += bytes((err, s.id)) + data
            crc = p.crc16(buf)
            buf += bytes((crc & 0xFF, crc >> 8))
        return [Reply(bytes(buf), gap or 0.0)]

    def _sync_write(self, packet: p.Packet, now: float) -> list[Reply]:
        prm = packet.params
        if packet.id != p.BROADCAST_ID or len(prm) < 4:
            return []
        address = prm[0] | prm[1] << 8
        length = prm[2] | prm[3] << 8
        live = self._responsive(now)
        step = 1 + length
        if length == 0 or (len(prm) - 4) % step:
            return []
        for k in range(4, len(prm), step):
            s = live.get(prm[k])
            if s is not None:
                s.write(address, prm[k + 1 : k + step], now)
        return []

    def _bulk_write(self, packet: p.Packet, now: float) -> list[Reply]:
        prm = packet.params
        if packet.id != p.BROADCAST_ID:
            return []
        live = self._responsive(now)
        k = 0
        while k + 5 <= len(prm):
            servo_id = prm[k]
            address = prm[k + 1] | prm[k + 2] << 8
            length = prm[k + 3] | prm[k + 4] << 8
            data = prm[k + 5 : k + 5 + length]
            if len(data) != length:
                break
            s = live.get(servo_id)
            if s is not None:
                s.write(address, data, now)
            k += 5 + length
        return []


def _backup(self: SimBus, packet: p.Packet, now: float) -> list[Reply]:
    out = []
    for s in self._targets(packet, now):
        out += self._unicast_reply(packet, s, s.backup(packet.params, now))
    return out


_HANDLERS = {
    p.CONTROL_TABLE_BACKUP: _backup,
    p.PING: SimBus._ping,
    p.READ: SimBus._read,
    p.WRITE: SimBus._write,
    p.REG_WRITE: SimBus._write,
    p.ACTION: SimBus._action,
    p.REBOOT: SimBus._reboot,
    p.FACTORY_RESET: SimBus._factory_reset,
    p.CLEAR: SimBus._clear,
    p.SYNC_READ: SimBus._sync_read,
    p.FAST_SYNC_READ: SimBus._fast_sync_read,
    p.SYNC_WRITE: SimBus._sync_write,
    p.BULK_READ: SimBus._bulk_read,
    p.FAST_BULK_READ: SimBus._bulk_read,
    p.BULK_WRITE: SimBus._bulk_write,
}


def make_bus(
    ids: Iterable[int] = DEFAULT_IDS,
    model: str | int = DEFAULT_MODEL,
    *,
    baudrate: int = DEFAULT_BAUDRATE,
    seed: int = 0,
    clock: Clock | None = None,
    models: dict[int, str] | None = None,
    positions: dict[int, float] | None = None,
    **servo_kwargs,
) -> SimBus:
    """A bus of servos ``ids`` (default the OpenMANIPULATOR-X: 11-15, XM430-W350, 1 Mbps).

    ``models`` and ``positions`` map an id to its own model and initial Present Position;
    ``servo_kwargs`` go to every SimServo (position, return_delay, reboot_time_s)."""
    bus = SimBus(baudrate=baudrate, seed=seed, clock=clock)
    for i in ids:
        m = (models or {}).get(i, model)
        kw = dict(servo_kwargs)
        if positions and i in positions:
            kw["position"] = positions[i]
        bus.add(SimServo(i, m, baudrate=baudrate, clock=bus.clock, **kw))
    return bus


def make_bus_for_config(config, baudrate: int | None = None, **kwargs) -> SimBus:
    """A bus with the servos of an arm config (anything with ``.baudrate`` and ``.joints``
    whose items have ``.servo_id`` and ``.model``, like twin.hardware.config.ArmConfig).
    Each servo starts at its joint's ``zero_offset_ticks`` (the rest pose) where given."""
    joints = list(config.joints)
    kwargs.setdefault(
        "positions",
        {j.servo_id: j.zero_offset_ticks for j in joints if hasattr(j, "zero_offset_ticks")},
    )
    return make_bus(
        [j.servo_id for j in joints],
        baudrate=baudrate or config.baudrate,
        models={j.servo_id: j.model for j in joints},
        **kwargs,
    )
