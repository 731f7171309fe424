"""One control-table item read from every servo of a bus in one transaction: Sync Read (a
status packet from each servo) or Fast Sync Read (one status packet for the whole chain).

A SyncRead holds its request, built once, and collects the replies the request brings: fed
the bytes as they arrive, it says when every servo is accounted for; afterwards ``ok`` and
``data`` hold what each servo answered, ``alerts`` the ids whose reply had the alert bit,
``errors`` the status error byte of each servo that refused, and ``garbled`` whether bytes
came that made no valid reply (so a missing servo's reply was damaged, not absent). A whole,
valid packet of the other kind (a late answer to an earlier fast read, or the other way
round) is stale, not damage.

Replies are matched by id: one lost or corrupt reply does not take the others with it. In a
fast reply each block's CRC covers the packet up to it, so a damaged block takes the blocks
after it with it, and the blocks before it stand.
"""

from __future__ import annotations

from collections.abc import Sequence

from twin.hardware.dxl import packet as p


class SyncRead:
    """The request and the replies of a (Fast) Sync Read of ``size`` bytes at ``address``."""

    fast = False

    def __init__(self, address: int, size: int, ids: Sequence[int]):
        self.address, self.size, self.ids = int(address), int(size), tuple(int(i) for i in ids)
        self.request = p.encode_sync_read(self.address, self.size, self.ids, self.fast)
        self.reply_bytes = len(self.ids) * (11 + self.size)  # wire bytes of every reply
        self.data = bytearray(len(self.ids) * self.size)  # servo k's bytes at k * size
        self.ok = [False] * len(self.ids)
        self.answered = 0  # servos that answered (valid data or a status error)
        self.alerts: list[int] = []
        self.errors: dict[int, int] = {}  # servo id -> its status error byte
        self.garbled = False
        self.done = False
        self._slot = {sid: k for k, sid in enumerate(self.ids)}
        self._parser = p.PacketParser()

    def begin(self) -> None:
        """Forget the replies of the last request (call as the request is sent)."""
        self.ok = [False] * len(self.ids)
        self.answered = 0
        self.alerts.clear()
        self.errors.clear()
        self.garbled = False
        self.done = False
        self._parser.reset()

    def feed(self, data: bytes) -> bool:
        """Take bytes from the wire; True once every servo has answered."""
        for item in self._parser.feed(data):
            if isinstance(item, p.CrcMismatch):
                self.garbled = True
            elif item.is_status and item.id != p.BROADCAST_ID:  # (a late fast reply)
                k = self._slot.get(item.id)
                if k is None or len(item.params) != self.size:
                    self.garbled = True  # not a reply to this request
                else:
                    self._answer(k, item.id, item.error or 0, item.params)
        self.done = self.answered == len(self.ids)
        return self.done

    def end(self) -> None:
        """No more bytes will come (the reply timeout passed): judge what is left over."""
        if self._parser.pending or self._parser.stray:
            self.garbled = True  # a reply cut short, or noise in its place

    @property
    def all_ok(self) -> bool:
        """Every servo answered with its data."""
        return self.answered == len(self.ids) and not self.errors

    def _answer(self, k: int, sid: int, error: int, data: bytes | bytearray) -> None:
        if self.ok[k] or sid in self.errors:
            return
        self.answered += 1
        if error & p.ERR_ALERT:
            self.alerts.append(sid)
        if error & ~p.ERR_ALERT:
            self.errors[sid] = error
            return
        self.data[k * self.size : (k + 1) * self.size] = data
        self.ok[k] = True


class FastSyncRead(SyncRead):
    """A Fast Sync Read: the chain answers with one status packet, a block per servo."""

    fast = True

    def __init__(self, address: int, size: int, ids: Sequence[int]):
        super().__init__(address, size, ids)
        self.reply_bytes = p.fast_status_size(len(self.ids), self.size)
        self._head = p.fast_status_head(len(self.ids), self.size)
        self._id_bytes = bytes(self.ids)
        self._buf = bytearray()

    def begin(self) -> None:
        super().begin()
        self._buf.clear()

    def feed(self, data: bytes) -> bool:
        self._buf += data
        start = self._buf.find(self._head)
        self.done = start >= 0 and len(self._buf) - start >= self.reply_bytes
        if self.done:
            self._take(start)
        return self.done

    def end(self) -> None:
        if self.done:
            return
        start = self._buf.find(self._head)
        if start >= 0:
            self._take(start)  # cut short: the blocks that came whole stand
        elif self._buf and not _whole_packets(self._buf):
            self.garbled = True  # a damaged header, or noise in the reply's place

    def _take(self, start: int) -> None:
        frame = self._buf[start : start + self.reply_bytes]
        size, step = self.size, self.size + 4
        if (
            len(frame) == self.reply_bytes
            and frame[9::step] == self._id_bytes
            and p.crc16(memoryview(frame)[:-2]) == frame[-2] | frame[-1] << 8
        ):
            # the last CRC covers the whole packet (the e-Manual's check): every block stands
            for k, sid in enumerate(self.ids):
                at = 8 + k * step
                self._answer(k, sid, frame[at], frame[at + 2 : at + 2 + size])
            return
        for k, (sid, error, data) in enumerate(p.fast_status_blocks(frame, size)):
            if sid != self.ids[k]:
                break  # the chain's order broke: what follows is not this servo's
            self._answer(k, sid, error, data)
        if self.answered < len(self.ids):
            self.garbled = True


def _whole_packets(data: bytes | bytearray) -> bool:
    """Whether ``data`` is nothing but whole, valid packets (late replies to an earlier
    request), not noise or a damaged reply."""
    parser = p.PacketParser()
    items = parser.feed(bytes(data))
    return all(isinstance(i, p.Packet) for i in items) and not (parser.pending or parser.stray)
