"""The arm host's channel: the messages between the parent and the host process.

In, on a pipe (a socket the host inherits): the HostSpec once, then Requests (Cmd, answered
by id with a Reply) and what drive plays (Play, PoseTarget: not answered). They pickle
under this module's name, which both processes import. HostLink is the parent's end.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from enum import Enum
from multiprocessing.connection import Connection

import numpy as np

from twin.animation.clip import Clip
from twin.animation.skeleton import Pose, Skeleton
from twin.errors import HardwareError
from twin.hardware.config import ArmConfig

START_TIMEOUT_S = 60.0  # a spawned interpreter imports numpy and the SDK (slow when loaded)


class Cmd(Enum):
    START = "start"  # open, check the servos, start the loop (payload: mode)
    MODE = "mode"  # payload: Mode
    RECOVER = "recover"
    ESTOP = "estop"  # answered with the ids not confirmed off
    STOP = "stop"  # on_exit, close, end the host
    BIND = "bind"  # payload: Skeleton
    PLAY = "play"  # payload: Play (answered: a clip the rig cannot play is refused)


@dataclass(frozen=True)
class Play:
    """Drive plays a clip by clock time. clip is None when the host has this key's clip."""

    key: tuple[int, int]  # (id of the clip in the caller, its version)
    clip: Clip | None
    wall: float
    playhead: float
    speed: float
    playing: bool
    loop: str
    expires: bool  # subject to the watchdog (the ECS republishes every frame)


@dataclass(frozen=True)
class PoseTarget:
    """Drive moves toward this pose (subject to the watchdog)."""

    wall: float
    rotations: np.ndarray  # (J, 4) x, y, z, w
    translations: np.ndarray  # (J, 3)
    scales: np.ndarray  # (J, 3)

    @classmethod
    def of(cls, wall: float, pose: Pose) -> PoseTarget:
        return cls(wall, pose.rotations.copy(), pose.translations.copy(), pose.scales.copy())


@dataclass(frozen=True)
class Request:
    id: int
    cmd: Cmd
    payload: object = None


@dataclass(frozen=True)
class Reply:
    id: int
    ok: bool
    result: object = None  # the result, or the exception


@dataclass(frozen=True)
class HostSpec:
    config: ArmConfig
    skeleton: Skeleton | None
    port: str
    baudrate: int
    rate_hz: float
    latency_ms: float | None
    parent_pid: int
    parent_command: str  # the parent as a user names it ('twin drive'): the port lock's owner
    shm_name: str
    realtime: str  # bus.realtime: auto, on, off (twin.hardware.realtime)


class HostLink:
    """The parent's end of the channel on conn (after the start): requests answered by id,
    their replies received by a thread of its own, and messages that are not answered;
    sends and the reply table under one lock. Its owner closes conn, then joins."""

    def __init__(self, conn: Connection):
        self.conn = conn
        self._next_id = 1
        self._waiting: dict[int, list] = {}
        self._lock = threading.Lock()
        self._receiver = threading.Thread(target=self._receive, name="twin-host-replies")
        self._receiver.daemon = True
        self._receiver.start()

    def request(self, cmd: Cmd, payload, timeout: float, where: str):
        """The result of the request, or its exception raised here; where names the arm
        in the messages of a host that does not answer or has ended."""
        done = threading.Event()
        slot: list = [done, None]  # the event, then the Reply the receiver puts there
        with self._lock:
            rid = self._next_id
            self._next_id += 1
            self._waiting[rid] = slot
            self.conn.send(Request(rid, cmd, payload))
        if not done.wait(timeout):
            with self._lock:
                self._waiting.pop(rid, None)
            raise HardwareError(f"{where}: the arm host did not respond")
        rep = slot[1]
        if rep is None:
            raise HardwareError(f"{where}: the arm host ended")
        if not rep.ok:
            raise rep.result
        return rep.result

    def post(self, msg) -> None:
        with self._lock:
            try:
                self.conn.send(msg)
            except (OSError, EOFError):
                pass

    def join(self, timeout: float) -> None:
        self._receiver.join(timeout)

    def _receive(self) -> None:
        conn = self.conn
        while True:
            try:
                rep = conn.recv()
            except (EOFError, OSError):
                break
            with self._lock:
                slot = self._waiting.pop(rep.id, None)
            if slot is not None:
                slot[1] = rep
                slot[0].set()
        with self._lock:  # the host is gone: nobody answers what is still waiting
            for slot in self._waiting.values():
                slot[0].set()
            self._waiting.clear()
