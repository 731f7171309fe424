"""DYNAMIXEL Protocol 2.0 packets: CRC-16, byte stuffing, encode, decode, streaming parser,
a prebuilt Sync Write for the control cycle and the blocks of a Fast Sync Read's status
packet. The simulated servos and the bus share it.

Wire format: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS... | CRC_L CRC_H`` where LEN
counts INST, the (stuffed) params and the CRC. The CRC (polynomial 0x8005, initial 0, no
reflection) covers every byte before it, after stuffing. Status packets have INST 0x55 and
an error byte before their params.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from twin.errors import HardwareError

# the status error byte (twin.hardware.dxl.errors), for the codec's users: the simulated servos
from twin.hardware.dxl.errors import (  # noqa: F401 (re-exported)
    ERR_ACCESS,
    ERR_ALERT,
    ERR_CRC,
    ERR_DATA_LENGTH,
    ERR_DATA_LIMIT,
    ERR_DATA_RANGE,
    ERR_INSTRUCTION,
    ERR_RESULT_FAIL,
    ERROR_NAMES,
)

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC
MAX_PACKET_LENGTH = 1024  # the LEN field's largest accepted value (the SDK's buffer size)

# Instructions
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
CONTROL_TABLE_BACKUP = 0x20
STATUS = 0x55
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93
FAST_BULK_READ = 0x9A

INSTRUCTION_NAMES = {
    PING: "ping",
    READ: "read",
    WRITE: "write",
    REG_WRITE: "reg write",
    ACTION: "action",
    FACTORY_RESET: "factory reset",
    REBOOT: "reboot",
    CLEAR: "clear",
    CONTROL_TABLE_BACKUP: "control table backup",
    STATUS: "status",
    SYNC_READ: "sync read",
    SYNC_WRITE: "sync write",
    FAST_SYNC_READ: "fast sync read",
    BULK_READ: "bulk read",
    BULK_WRITE: "bulk write",
    FAST_BULK_READ: "fast bulk read",
}


class PacketError(HardwareError):
    """A byte string is not a valid Protocol 2.0 packet."""


class CrcMismatch(PacketError):
    """A packet's CRC does not match its bytes."""

    def __init__(self, message: str, packet_id: int, instruction: int, size: int = 0):
        super().__init__(message)
        self.packet_id = packet_id
        self.instruction = instruction
        self.size = size  # bytes on the wire


def _make_crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        crc = i << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC_TABLE = _make_crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """DYNAMIXEL CRC-16 (poly 0x8005, MSB first, initial value ``crc``) of ``data``."""
    table = CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ table[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert FD after every FF FF FD in ``body`` (instruction + params, after the header).

    Matching starts with the header's last bytes absent, as the SDK does: only FF FF FD
    sequences inside ``body`` count.
    """
    if b"\xff\xff\xfd" not in body:
        return bytes(body)
    return bytes(body).replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    """Remove the FD inserted after every FF FF FD (the inverse of :func:`stuff`)."""
    if b"\xff\xff\xfd\xfd" not in body:
        return bytes(body)
    return bytes(body).replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


@dataclass(frozen=True)
class Packet:
    """A decoded packet. ``error`` is None for instruction packets, the error byte for status."""

    id: int
    instruction: int
    params: bytes = b""
    error: int | None = None
    size: int = field(default=0, compare=False)  # bytes on the wire, when decoded

    @property
    def is_status(self) -> bool:
        return self.instruction == STATUS

    def encode(self) -> bytes:
        if self.instruction == STATUS:
            return encode_status(self.id, self.error or 0, self.params)
        return encode_instruction(self.id, self.instruction, self.params)


def _frame(packet_id: int, body: bytes) -> bytes:
    if not 0 <= packet_id <= 0xFF:
        raise PacketError(f"packet id {packet_id} is outside 0..255")
    stuffed = stuff(body)
    length = len(stuffed) + 2
    if length > 0xFFFF:
        raise PacketError(f"packet too long ({length} bytes after the length field)")
    head = HEADER + bytes((packet_id, length & 0xFF, length >> 8)) + stuffed
    crc = crc16(head)
    return head + bytes((crc & 0xFF, crc >> 8))


def encode_instruction(packet_id: int, instruction: int, params: bytes = b"") -> bytes:
    """Wire bytes of an instruction packet (stuffed, with CRC)."""
    return _frame(packet_id, bytes((instruction,)) + bytes(params))


def encode_status(packet_id: int, error: int, params: bytes = b"") -> bytes:
    """Wire bytes of a status packet (INST 0x55, error byte, params; stuffed, with CRC)."""
    return _frame(packet_id, bytes((STATUS, error & 0xFF)) + bytes(params))


def encode_sync_read(address: int, size: int, ids: Sequence[int], fast: bool = False) -> bytes:
    """Wire bytes of a (Fast) Sync Read request of ``size`` bytes at ``address`` from ``ids``."""
    params = bytes((address & 0xFF, address >> 8, size & 0xFF, size >> 8, *ids))
    return encode_instruction(BROADCAST_ID, FAST_SYNC_READ if fast else SYNC_READ, params)


def fast_status_size(count: int, size: int) -> int:
    """Wire bytes of the status packet answering a Fast Sync Read of ``size`` bytes from
    ``count`` servos: the header, then error, id, data and CRC for each servo."""
    return 8 + count * (size + 4)


def fast_status_head(count: int, size: int) -> bytes:
    """The first 8 bytes of that status packet (header, broadcast id, length, STATUS)."""
    length = fast_status_size(count, size) - 7
    return HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, STATUS))


def fast_status_blocks(data: bytes | bytearray, size: int) -> list[tuple[int, int, bytes]]:
    """(id, error, data) of each servo's block of a Fast Sync Read status packet, in order.

    ``data`` is the packet's wire bytes from its header on (the packet is not byte-stuffed).
    Each block ends with the CRC of the whole packet up to it, so the walk stops at the
    first block that is cut short or whose CRC fails: every block after it is lost too."""
    mv = memoryview(data)
    if len(mv) < 8 or bytes(mv[:5]) != HEADER + bytes((BROADCAST_ID,)) or mv[7] != STATUS:
        return []
    end = min(len(mv), 7 + (mv[5] | mv[6] << 8))
    step = size + 4
    crc = crc16(mv[:8])
    out = []
    for at in range(8, end - step + 1, step):
        crc = crc16(mv[at : at + size + 2], crc)
        if crc != mv[at + size + 2] | mv[at + size + 3] << 8:
            break
        out.append((mv[at + 1], mv[at], bytes(mv[at + 2 : at + 2 + size])))
        crc = crc16(mv[at + size + 2 : at + step], crc)
    return out


class SyncWrite:
    """A Sync Write of ``size`` bytes at ``address`` to ``ids``, built once: each
    :meth:`build` writes the values into the prebuilt packet and computes its CRC.

    Values are integers (signed or not; the low ``size`` bytes go on the wire), one per id
    in the order given. A packet whose data happens to contain FF FF FD is stuffed (rare:
    it costs a second encode)."""

    def __init__(self, address: int, size: int, ids: Sequence[int]):
        if size not in (1, 2, 4):
            raise PacketError(f"sync write data size {size}: must be 1, 2 or 4 bytes")
        self.address, self.size, self.ids = int(address), int(size), tuple(int(i) for i in ids)
        n = len(self.ids)
        length = 1 + 4 + n * (1 + size) + 2  # instruction, address + size, id + data each, CRC
        head = HEADER + bytes((BROADCAST_ID, length & 0xFF, length >> 8, SYNC_WRITE))
        head += bytes((address & 0xFF, address >> 8, size, 0))
        self._buf = bytearray(head) + bytearray(n * (1 + size) + 2)
        self._rows = np.frombuffer(self._buf, dtype=np.uint8)[len(head) : -2].reshape(n, 1 + size)
        self._rows[:, 0] = self.ids

    def build(self, values) -> bytes:
        """The packet's wire bytes with ``values`` (one per id)."""
        v = np.asarray(values).astype("<i8", copy=False).reshape(-1)
        if v.size != len(self.ids):
            raise PacketError(f"sync write: {v.size} values for {len(self.ids)} ids")
        self._rows[:, 1:] = v.view(np.uint8).reshape(-1, 8)[:, : self.size]
        buf = self._buf
        if b"\xff\xff\xfd" in buf[7:-2]:
            return encode_instruction(BROADCAST_ID, SYNC_WRITE, bytes(buf[8:-2]))
        crc = crc16(memoryview(buf)[:-2])
        buf[-2], buf[-1] = crc & 0xFF, crc >> 8
        return bytes(buf)


def decode(data: bytes) -> Packet:
    """Decode exactly one packet (wire bytes, stuffed). Raises PacketError / CrcMismatch."""
    data = bytes(data)
    if len(data) < 10:
        raise PacketError(f"packet too short ({len(data)} bytes, at least 10 needed)")
    if data[:4] != HEADER:
        raise PacketError(f"bad header {data[:4].hex(' ')} (expected ff ff fd 00)")
    length = data[5] | (data[6] << 8)
    if length < 3:
        raise PacketError(f"length field {length} is below 3")
    if len(data) != 7 + length:
        raise PacketError(f"length field says {7 + length} bytes, got {len(data)}")
    crc = data[-2] | (data[-1] << 8)
    body_raw = data[7:-2]
    if crc16(data[:-2]) != crc:
        raise CrcMismatch(
            f"CRC mismatch: packet says {crc:04x}, bytes give {crc16(data[:-2]):04x}",
            data[4],
            body_raw[0],
            len(data),
        )
    body = unstuff(body_raw)
    instruction = body[0]
    if instruction == STATUS:
        if len(body) < 2:
            raise PacketError("status packet without an error byte")
        return Packet(data[4], STATUS, body[2:], body[1], len(data))
    return Packet(data[4], instruction, body[1:], None, len(data))


class PacketParser:
    """Splits a byte stream into packets, skipping garbage and resynchronising on headers.

    ``feed(data)`` returns a list of items: :class:`Packet` for good packets and
    :class:`CrcMismatch` for framed packets whose CRC failed (a servo answers those with a
    CRC error). Bytes that cannot start a packet are dropped and counted in ``garbage``.
    A header whose packet never completes can be dropped with :meth:`expire`. ``stray``
    counts the bytes dropped since the last item: noise, or the rest of a damaged packet.
    """

    def __init__(self, max_length: int = MAX_PACKET_LENGTH):
        self.max_length = max_length
        self._buf = bytearray()
        self.garbage = 0
        self.stray = 0
        self.crc_errors = 0
        self.packets = 0

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()
        self.stray = 0

    def _drop(self, count: int) -> None:
        del self._buf[:count]
        self.garbage += count
        self.stray += count

    def expire(self) -> None:
        """Give up on the partial packet in the buffer (its header) and rescan the rest."""
        if self._buf:
            self._drop(1)

    def feed(self, data: bytes) -> list[Packet | CrcMismatch]:
        buf = self._buf
        buf += data
        out: list[Packet | CrcMismatch] = []
        while buf:
            start = buf.find(HEADER)
            if start < 0:
                # keep a possible header prefix at the end
                keep = 0
                for k in (3, 2, 1):
                    if len(buf) >= k and bytes(buf[-k:]) == HEADER[:k]:
                        keep = k
                        break
                self._drop(len(buf) - keep)
                return out
            if start:
                self._drop(start)
            if len(buf) < 7:
                return out
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > self.max_length or buf[4] == 0xFD:
                # not a real header (FF FF FD 00 inside data, or an impossible length)
                self._drop(1)
                continue
            total = 7 + length
            if len(buf) < total:
                return out
            frame = bytes(buf[:total])
            try:
                out.append(decode(frame))
                self.packets += 1
                self.stray = 0
                del buf[:total]
            except CrcMismatch as exc:
                self.crc_errors += 1
                out.append(exc)
                self.stray = 0
                # resync after this header only: a real packet may start inside
                del buf[0]
            except PacketError:
                self._drop(1)
        return out
