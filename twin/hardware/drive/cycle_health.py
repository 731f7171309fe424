"""Whether a cycle's servos answered, and the fault it makes when they did not.

CycleHealth counts the cycles every servo answered (good_cycles, good_span_s), keeps the
servos that raised their alert bit (alerted: recovery reboots them), and turns a cycle's
result or a bus error into the fault event and message the controller fires, through the
consecutive-failure count of FaultMonitor (twin.hardware.drive.safety)."""

from __future__ import annotations

from collections.abc import Callable

from twin.hardware.drive.safety import FaultMonitor
from twin.hardware.drive.states import Event
from twin.hardware.dxl.bus import BusError, hardware_error_words
from twin.hardware.dxl.servo_bus import ServoBus

Fault = tuple[Event, str]  # what the controller fires: the event and the fault message


class CycleHealth:
    def __init__(self, monitor: FaultMonitor, n_servos: int, clock: Callable[[], float]):
        self.monitor = monitor
        self.n_servos = n_servos
        self.clock = clock
        self.good_cycles = 0  # cycles every servo answered
        self._good_first: float | None = None
        self._good_last: float | None = None
        self.alerted: list[int] = []

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        if self._good_first is None:
            return 0.0
        assert self._good_last is not None, "judge sets both ends together"
        return self._good_last - self._good_first

    def judge(self, res, bus: ServoBus) -> Fault | None:
        """The fault a cycle's reading (ok, alerts, reasons) makes, or None."""
        if res.ok.all():
            now = self.clock()
            self.good_cycles += 1
            if self._good_first is None:
                self._good_first = now
            self._good_last = now
        if res.alerts:
            return self._hardware_alert(res.alerts, bus)
        if not res.ok.all():
            return self._comm_failure({bus.servo(s): why for s, why in res.reasons.items()}, bus)
        self.monitor.success()
        return None

    def bus_failure(self, exc: BusError, bus: ServoBus) -> Fault | None:
        """The fault a failed bus transfer makes, or None (not yet max_comm_failures)."""
        return self._comm_failure({bus.servo(exc.servo_id): exc.reason}, bus)

    def _comm_failure(self, who_reasons: dict[str, str], bus: ServoBus) -> Fault | None:
        if len(who_reasons) == self.n_servos and len(set(who_reasons.values())) == 1:
            why = next(iter(who_reasons.values()))
            who_reasons = {f"every servo ({bus.where()})": why}
        message = self.monitor.failure(who_reasons)
        return None if message is None else (Event.COMM_FAULT, message)

    def _hardware_alert(self, ids: list[int], bus: ServoBus) -> Fault:
        parts = []
        for sid in ids:
            try:
                words = hardware_error_words(bus.hardware_error(sid))
                parts.append(f"{bus.servo(sid)}: hardware error: {words}")
            except BusError as exc:
                parts.append(f"{bus.servo(sid)}: hardware error (status unreadable: {exc.reason})")
        self.alerted = list(ids)
        return Event.HARDWARE_ALERT, "; ".join(parts) + "; streaming stopped"
