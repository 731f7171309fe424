"""One cycle of the controller's mode on the bus, and what the cycles leave behind.

A drive cycle: one sync write of goals, one sync read of present positions; the next
goals are computed (twin.hardware.drive.playback) while the replies are on the wire. A
mirror cycle: one sync read. A failed cycle counts toward a fault (CycleHealth); an
unexpected error is a fault, never a crash of the loop. The controller
(twin.hardware.drive.controller) switches the modes; this runs them.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from twin.hardware.config import ArmConfig
from twin.hardware.drive.cycle_health import CycleHealth
from twin.hardware.drive.measured import MeasuredState
from twin.hardware.drive.playback import Playback
from twin.hardware.drive.safety import FaultMonitor
from twin.hardware.drive.states import DriveState, DriveStateMachine, Event, Mode
from twin.hardware.dxl.bus import BusError
from twin.hardware.dxl.servo_bus import ServoBus


class DriveCycle:
    """Attributes: goal_ticks (J,), animation_time (clip time of those goals, None when not
    from a clip), present_ticks (J,), present_ok (J,), tracking_error_deg (J,) (goal −
    present, servo degrees), measured (the latest reading, for any thread), health,
    pending (the next goals and their clip time, or None: computed at the send) and
    last_cycle_s (set by whoever runs the cycles: the rate 0 look-ahead)."""

    def __init__(
        self,
        config: ArmConfig,
        bus: ServoBus,
        machine: DriveStateMachine,
        playback: Playback,
        clock: Callable[[], float],
    ):
        self.config = config
        self.bus = bus
        self.machine = machine
        self.playback = playback
        self.clock = clock
        n = len(config.joints)
        self.health = CycleHealth(FaultMonitor(config.max_comm_failures), n, clock)
        self.measured = MeasuredState()
        self.goal_ticks = np.zeros(n, dtype=np.int64)
        self.present_ticks = np.zeros(n, dtype=np.int64)
        self.present_ok = np.zeros(n, dtype=bool)
        self.tracking_error_deg = np.zeros(n)
        self.animation_time: float | None = None  # clip time of the goals last sent
        self.pending: tuple[np.ndarray, float | None] | None = None
        self.last_cycle_s = 0.0

    def store_present(self, ticks: np.ndarray, ok: np.ndarray) -> None:
        self.present_ticks = ticks
        self.present_ok = ok
        self.measured.store(ticks)

    def enter_fault(self, event: Event, message: str) -> None:
        if self.machine.fire(event, message):
            self.pending = None

    def run(self, now: float, t_next: float | None) -> None:
        """One cycle of the current mode; an unexpected error is a fault, never a crash."""
        try:
            if self.machine.mode is Mode.DRIVE:
                self.drive(now, t_next)
            else:
                self.mirror()
        except Exception as exc:  # never let the loop die: report it as a fault
            self.bus.release()  # the cycle may have left replies unread
            self.enter_fault(Event.COMM_FAULT, f"internal error in the bus loop: {exc!r}")

    def goals_at(self, t_send: float, dt: float) -> tuple[np.ndarray, float | None]:
        """(goals, clip time they were sampled at, or None) for a send at t_send."""
        goals, at, fresh = self.playback.goals(t_send, dt)
        self.machine.fire(Event.SOURCE_FRESH if fresh else Event.SOURCE_LOST)
        return goals, at

    def drive(self, now: float, t_next: float | None) -> None:
        bus = self.bus
        with bus.lock:
            if not self.machine.streaming:
                return  # an emergency stop came first
            if self.pending is None:
                self.pending = self.goals_at(now, self.playback.dt(now))
            goals, at = self.pending
            try:
                bus.write_goals(goals)
            except BusError as exc:
                self._bus_failure(exc)  # pending stays: the same goal is sent again next cycle
                return
            self.goal_ticks = goals
            self.animation_time = at
            self.playback.last_send = now
            try:
                bus.request_positions()
            except BusError as exc:
                self.pending = None
                self._bus_failure(exc)
                return
            # the replies are on the wire: compute the next goals meanwhile
            if t_next is None:
                t_next = now + max(self.last_cycle_s, 1e-4)
            self.pending = self.goals_at(t_next, self.playback.dt(t_next))
            try:
                res = bus.receive_positions()
            except BusError as exc:
                self._bus_failure(exc)
                return
        self.store_present(res.ticks, res.ok)
        err = (goals - res.ticks) / self.config.arrays.ticks_per_rad
        self.tracking_error_deg = np.where(res.ok, np.degrees(err), np.nan)
        self._check_result(res)

    def mirror(self) -> None:
        bus = self.bus
        with bus.lock:
            if self.machine.mode is not Mode.MIRROR or self.machine.state is not DriveState.RUNNING:
                return
            try:
                res = bus.read_positions()
            except BusError as exc:
                self._bus_failure(exc)
                return
        self.store_present(res.ticks, res.ok)
        self._check_result(res)

    def brake(self, cancelled: Callable[[], bool], limit_s: float = 2.0) -> None:
        """Bring the goals to a stop at the acceleration limit, as the watchdog's hold does,
        instead of freezing them mid-move (a stop from full speed in one cycle); at most
        limit_s, and not past an emergency stop (cancelled) or a failed write."""
        limiter, rate_hz = self.playback.limiter, self.playback.rate_hz
        dt = 1.0 / rate_hz if rate_hz > 0 else 0.01
        end = self.clock() + limit_s
        while np.any(limiter.velocity) and self.clock() < end:
            goals = limiter.hold(dt)
            with self.bus.lock:
                if cancelled():
                    return
                try:
                    self.bus.write_goals(goals)
                except BusError:
                    return
            self.goal_ticks = goals
            time.sleep(dt)

    def _check_result(self, res) -> None:
        fault = self.health.judge(res, self.bus)
        if fault is not None:
            self.enter_fault(*fault)

    def _bus_failure(self, exc: BusError) -> None:
        fault = self.health.bus_failure(exc, self.bus)
        if fault is not None:
            self.enter_fault(*fault)
