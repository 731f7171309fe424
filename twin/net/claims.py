"""Who drives a served arm: one peer's claim, its lease, and its end.

A peer claims with the Zenoh query ``twin/<domain>/drive`` (name, Zenoh session id, the
GIDs of its publishers) and renews it at least every DRIVER_LEASE_S; samples whose
attachment GID is not the driver's are refused. When the driver's session ends (its
liveliness tokens go) or it falls silent, the arm holds."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import zenoh

from twin.errors import TwinError

if TYPE_CHECKING:
    from twin.net.arm import HostedArm

DRIVER_LEASE_S = 2.0  # renewals come every 0.25 s; a loaded peer may be late


@dataclass
class Driver:
    name: str
    zid: str
    gids: set[bytes]
    since: float = field(default_factory=time.time)
    last_seen: float = field(default_factory=time.monotonic)


class DriveClaims:
    """The driver of one arm, if any. lock guards driver; on_claimed runs under it when a
    new driver takes over (the server forgets the last driver's pose target there).

    log: a line for the operator; refuse(key, message): a refusal, logged at most so
    often per key."""

    def __init__(
        self,
        arm: HostedArm,
        log: Callable[[str], None],
        refuse: Callable[[tuple, str], None],
        on_claimed: Callable[[], None],
    ):
        self.arm = arm
        self.log = log
        self.refuse = refuse
        self.on_claimed = on_claimed
        self.driver: Driver | None = None
        self.lock = threading.RLock()

    def driver_name(self) -> str:
        return self.driver.name if self.driver else "nobody"

    def release(self) -> None:
        """End the claim, whoever holds it, without holding the arm (emergency stop)."""
        with self.lock:
            self.driver = None

    def check_lease(self, now: float) -> None:
        with self.lock:
            d = self.driver
            if d is not None and now - d.last_seen > DRIVER_LEASE_S:
                self.driver = None
                self.log(f"driver {d.name} silent for {DRIVER_LEASE_S:g} s: holding the arm")
                self.hold()

    def hold(self) -> None:
        try:
            self.arm.hold()
        except TwinError as exc:
            self.log(f"hold failed: {exc}")

    def claim(self, query: zenoh.Query) -> dict:
        """The reply to a drive claim, renewal or release (switching to drive waits for
        the bus: call it off Zenoh's thread)."""
        try:
            req = json.loads(query.payload.to_bytes() if query.payload else b"")
            name, zid = str(req["name"]), str(req["zid"])
            gids = {bytes.fromhex(g) for g in req.get("gids", [])}
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            self.log(f"refused: malformed drive claim ({exc!r})")
            return {"ok": False, "message": f"malformed drive claim: {exc!r}"}
        with self.lock:
            d = self.driver
            if req.get("release"):
                if d is not None and d.zid == zid:
                    self.driver = None
                    self.log(f"{d.name} stopped driving: holding the arm")
                    self.hold()
                return {"ok": True, "message": "released"}
            # the driver renews; or recovers, when an emergency stop is faulting the arm
            # before it has released the claim (the stop releases it right after)
            recovering = bool(req.get("recover")) and self.arm.state.faulted
            if d is not None and d.zid == zid and not recovering:
                d.last_seen = time.monotonic()
                return {"ok": True, "message": "driving", "driver": d.name}
            if d is not None and d.zid != zid:
                since = time.strftime("%H:%M:%S", time.localtime(d.since))
                msg = f"{d.name} drives the arm (since {since}); only one peer drives at a time"
                self.refuse(("claim", zid), f"drive claim from {name}: {msg}")
                return {"ok": False, "message": msg, "driver": d.name}
        state = self.arm.state
        if state.faulted:
            if not req.get("recover"):
                msg = (
                    f"the arm is in state {state} ({self.arm.fault}); claim with recover "
                    "(twin drive --connect … --recover) to clear it"
                )
                self.refuse(("claim", zid, state), f"drive claim from {name}: {msg}")
                return {"ok": False, "message": msg}
            self.log(f"{name} recovers the arm from {state}")
            self.arm.recover()
        self.arm.drive()  # HardwareError (e.g. a servo outside its limits) → refused
        with self.lock:
            if self.driver is not None and self.driver.zid != zid:  # someone else won meanwhile
                return {"ok": False, "message": f"{self.driver.name} drives the arm"}
            self.driver = Driver(name, zid, gids)
            self.on_claimed()
            self.hold()
        self.log(f"{name} drives the arm")
        return {"ok": True, "message": "driving", "driver": name}

    def on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.DELETE:
            return
        parts = str(sample.key_expr).split("/")
        if len(parts) < 6 or parts[5] != "NN":
            return
        with self.lock:
            d = self.driver
            if d is not None and parts[2] == d.zid:
                self.driver = None
                self.log(f"driver {d.name} lost (its node left): holding the arm")
                self.hold()

    def from_driver(self, att, what: str) -> bool:
        """Whether a sample with this attachment comes from the driver (logs when not)."""
        gid = att.gid if att is not None else None
        with self.lock:
            d = self.driver
            if d is not None and gid in d.gids:
                d.last_seen = time.monotonic()
                return True
        who = f"GID {gid.hex()}" if gid else "a peer without attachment"
        if d is None:
            self.refuse((what, gid), f"{what} from {who}: nobody has claimed driving "
                        "(twin drive --connect claims)")  # fmt: skip
        else:
            self.refuse((what, gid), f"{what} from {who}: {d.name} drives the arm")
        return False
