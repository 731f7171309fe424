"""The arm host's status: shared memory the host writes after every cycle, under a
sequence lock, and the client reads (mode, state, fault text, cycle counts and rates,
goals, present positions, tracking error, and a ring of the last cycles for a recorder).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import TYPE_CHECKING

import numpy as np

from twin.errors import HardwareError
from twin.hardware.drive.states import DriveState, Mode

if TYPE_CHECKING:
    from twin.hardware.ecs_adapter import HardwareSystem

RING = 1024  # cycles kept for a recorder between two reads
FAULT_BYTES = 4096
STATES = list(DriveState)  # a state's number in the block
MODES = list(Mode)


class StatusBlock:
    """Views into the shared memory both sides map (the host writes, the client reads)."""

    # header slots (float64)
    SEQ, CYCLES, HZ, AVG_HZ, LAST_S, STATE, MODE, ANIM_T, HEAD, FAULT_LEN = range(10)
    MEASURED, GOOD, GOOD_S = range(10, 13)
    HEADER = 16
    # ring row: these, then goals, present positions, ok (n each)
    R_CYCLE, R_ANIM_T, R_STATE, R_END, R_PLAYING, R_DUE, R_START = range(7)
    ROW = 7

    def __init__(self, shm: shared_memory.SharedMemory, n: int):
        self.shm = shm
        self.n = n
        buf = shm.buf
        h = self.HEADER
        self.header = np.ndarray((h,), np.float64, buf, 0)
        off = h * 8
        self.now = np.ndarray((4, n), np.float64, buf, off)  # goal, present, ok, error
        off += 4 * n * 8
        self.ring = np.ndarray((RING, self.ROW + 3 * n), np.float64, buf, off)
        off += RING * (self.ROW + 3 * n) * 8
        self.fault = np.ndarray((FAULT_BYTES,), np.uint8, buf, off)

    @staticmethod
    def size(n: int) -> int:
        return (StatusBlock.HEADER + 4 * n + RING * (StatusBlock.ROW + 3 * n)) * 8 + FAULT_BYTES

    # writer side
    def write(self, hw: HardwareSystem, record: bool) -> None:
        h = self.header
        h[self.SEQ] += 1  # odd: being written
        h[self.CYCLES] = hw.cycles
        h[self.HZ] = hw.cycle_hz
        h[self.AVG_HZ] = hw.average_hz
        h[self.LAST_S] = hw.last_cycle_s
        h[self.STATE] = STATES.index(hw.state)
        h[self.MODE] = MODES.index(hw.mode)
        t = hw.animation_time
        h[self.ANIM_T] = np.nan if t is None else t
        h[self.MEASURED] = hw.measured_ticks is not None
        h[self.GOOD] = hw.good_cycles
        h[self.GOOD_S] = hw.good_span_s
        self.now[0] = hw.goal_ticks
        self.now[1] = hw.present_ticks
        self.now[2] = hw.present_ok
        self.now[3] = hw.tracking_error_deg
        text = (hw.fault or "").encode()[:FAULT_BYTES]
        self.fault[: len(text)] = np.frombuffer(text, np.uint8)
        h[self.FAULT_LEN] = len(text) if hw.fault is not None else -1
        if record:
            k = int(h[self.HEAD]) % RING
            n, r = self.n, self.ROW
            row = self.ring[k]
            row[self.R_CYCLE] = hw.cycles
            row[self.R_ANIM_T] = h[self.ANIM_T]
            row[self.R_STATE] = h[self.STATE]
            row[self.R_END] = hw.last_cycle_at
            row[self.R_PLAYING] = hw.playing
            due = hw.last_cycle_due
            row[self.R_DUE] = np.nan if due is None else due
            row[self.R_START] = hw.last_cycle_started_at
            row[r : r + n] = hw.goal_ticks
            row[r + n : r + 2 * n] = hw.present_ticks
            row[r + 2 * n :] = hw.present_ok
            h[self.HEAD] += 1
        h[self.SEQ] += 1  # even: consistent

    # reader side
    def read(self, since: int | None = None):
        """(header, now, fault, ring rows after head `since` or None), copied consistently."""
        while True:
            s1 = self.header[self.SEQ]
            if s1 % 2:
                time.sleep(0)
                continue
            header = self.header.copy()
            now = self.now.copy()
            length = int(header[self.FAULT_LEN])
            fault = bytes(self.fault[:length]).decode(errors="replace") if length >= 0 else None
            rows = None
            if since is not None:
                head = int(header[self.HEAD])
                rows = self.ring[np.arange(max(since, head - RING), head) % RING]
            if self.header[self.SEQ] == s1:
                return header, now, fault, rows


@dataclass
class CycleRecord:
    """One cycle as a recorder (on_cycle) sees it in the caller's process."""

    cycles: int
    animation_time: float | None
    state: DriveState
    last_cycle_at: float  # clock time the cycle ended (the same clock in both processes)
    playing: bool  # its goals came from a clip that runs (not paused)
    last_cycle_due: float | None  # when it was scheduled to start (None at rate 0)
    last_cycle_started_at: float  # when it started (its sync write went out right after)
    goal_ticks: np.ndarray
    present_ticks: np.ndarray
    present_ok: np.ndarray
    joint_map: object


def cycle_records(rows, n: int, joint_map) -> list[CycleRecord]:
    """The ring rows (of an arm with n joints) as CycleRecords."""
    b, r = StatusBlock, StatusBlock.ROW
    records = []
    for row in rows:
        t, due = row[b.R_ANIM_T], row[b.R_DUE]
        records.append(
            CycleRecord(
                int(row[b.R_CYCLE]),
                None if np.isnan(t) else float(t),
                STATES[int(row[b.R_STATE])],
                float(row[b.R_END]),
                bool(row[b.R_PLAYING]),
                None if np.isnan(due) else float(due),
                float(row[b.R_START]),
                row[r : r + n].astype(np.int64),
                row[r + n : r + 2 * n].astype(np.int64),
                row[r + 2 * n :].astype(bool),
                joint_map,
            )
        )
    return records


class HostStatusView:
    """The host's status as HardwareSystem's attributes (mode, state, fault, cycle counts
    and rates, goals, present positions, tracking error), read from the block; the latest
    read stays readable after the block is gone. Its owner sets _block (None until the host
    starts and after it ends), _last, _seen (ring head already handed on) and joint_names."""

    _block: StatusBlock | None
    _last: tuple | None
    _seen: int
    joint_names: list[str]

    def _read_status(self, rows: bool = False):
        if self._block is None:
            return self._last
        self._last = self._block.read(self._seen if rows else None)
        return self._last

    def _status(self):
        status = self._read_status()
        if status is None:
            raise HardwareError("the arm host has not started")
        return status

    @property
    def mode(self) -> Mode:
        status = self._read_status()
        return Mode.OFF if status is None else MODES[int(status[0][StatusBlock.MODE])]

    @property
    def state(self) -> DriveState:
        status = self._read_status()
        return DriveState.IDLE if status is None else STATES[int(status[0][StatusBlock.STATE])]

    @property
    def fault(self) -> str | None:
        status = self._read_status()
        return None if status is None else status[2]

    @property
    def cycles(self) -> int:
        status = self._read_status()
        return 0 if status is None else int(status[0][StatusBlock.CYCLES])

    @property
    def cycle_hz(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.HZ])

    @property
    def good_cycles(self) -> int:
        """Cycles every servo answered."""
        status = self._read_status()
        return 0 if status is None else int(status[0][StatusBlock.GOOD])

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.GOOD_S])

    @property
    def average_hz(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.AVG_HZ])

    @property
    def last_cycle_s(self) -> float:
        status = self._read_status()
        return 0.0 if status is None else float(status[0][StatusBlock.LAST_S])

    @property
    def animation_time(self) -> float | None:
        status = self._read_status()
        t = np.nan if status is None else status[0][StatusBlock.ANIM_T]
        return None if np.isnan(t) else float(t)

    def _now_row(self, k: int) -> np.ndarray:
        status = self._read_status()
        if status is None:
            return np.zeros(len(self.joint_names))
        return status[1][k]

    @property
    def goal_ticks(self) -> np.ndarray:
        return self._now_row(0).astype(np.int64)

    @property
    def present_ticks(self) -> np.ndarray:
        return self._now_row(1).astype(np.int64)

    @property
    def present_ok(self) -> np.ndarray:
        return self._now_row(2).astype(bool)

    @property
    def tracking_error_deg(self) -> np.ndarray:
        return self._now_row(3).copy()

    @property
    def measured_ticks(self) -> np.ndarray | None:
        status = self._read_status()
        if status is None or not status[0][StatusBlock.MEASURED]:
            return None
        return status[1][1].astype(np.int64)
