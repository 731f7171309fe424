"""BusWorker: the thread that runs the bus cycles at a fixed rate, with a mailbox.

The worker knows nothing of servos: it calls ``cycle(start, t_next)`` whenever
``active()`` says there is one to run, paced at rate_hz (0 = back to back), and runs the
functions posted with call() between cycles, so they never interleave with a cycle. A
cycle that overran drops the missed ones instead of bursting to catch up. A cycle is
due at the first slot of the schedule not yet served (after an overrun: the first slot it
missed), so its start − due is all it was late.

With realtime_priority the thread runs its cycles and waits at that SCHED_FIFO priority
(twin.hardware.realtime; the arm host has checked that it may) and the posted functions at
normal priority: they are set-up transactions, whose replies dynamixel-sdk polls for. It
then sleeps until SPIN_S before a cycle is due and spins to it: a timed wait wakes up
about 0.1 ms late, the spin starts the cycle within tens of microseconds, for SPIN_S of
CPU a cycle. At normal priority a wake-up waits for a CPU (milliseconds on a busy
machine), which no spin shortens: it sleeps all the way, and the thread asks the normal
scheduler for a short slice instead (twin.hardware.realtime.request_short_slice), which
has it picked sooner when it wakes.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

from twin.errors import HardwareError
from twin.hardware.realtime import request_short_slice, set_thread_priority

RATE_WINDOW = 200  # cycles the rolling rate (cycle_hz) is measured over
SPIN_S = 250e-6  # the end of each wait between cycles, spent spinning


class BusWorker:
    """cycles, cycle_hz (rolling), last_cycle_s, first_cycle_at / last_cycle_at (run
    average = (cycles - 1) / (last - first)); last_cycle_due (when the latest cycle was
    scheduled to start; None at rate 0) and last_cycle_started_at (when it started)."""

    def __init__(
        self,
        rate_hz: float,
        clock: Callable[[], float] = time.perf_counter,
        name: str = "twin-hardware",
        realtime_priority: int | None = None,
    ):
        self.rate_hz = float(rate_hz)
        self.realtime_priority = realtime_priority
        self.clock = clock
        self.name = name
        self.cycles = 0
        self.cycle_hz = 0.0
        self.last_cycle_s = 0.0
        self.first_cycle_at: float | None = None
        self.last_cycle_at: float | None = None
        self.last_cycle_due: float | None = None
        self.last_cycle_started_at: float | None = None
        self._commands: queue.Queue = queue.Queue()
        self._wake = threading.Event()
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._window: list[float] = []

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def average_hz(self) -> float:
        """Cycles per second over the whole run so far."""
        if self.first_cycle_at is None or self.last_cycle_at is None or self.cycles < 2:
            return 0.0
        span = self.last_cycle_at - self.first_cycle_at
        return (self.cycles - 1) / span if span > 0 else 0.0

    def on_worker_thread(self) -> bool:
        return threading.current_thread() is self._thread

    def start(
        self,
        cycle: Callable[[float, float | None], None],
        active: Callable[[], bool],
        after_cycle: Callable[[], None] | None = None,
    ) -> None:
        self._stopping = False
        self._thread = threading.Thread(
            target=self._loop, args=(cycle, active, after_cycle), name=self.name, daemon=True
        )
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        if self._thread is None:
            return
        self._stopping = True
        self._wake.set()
        self._thread.join(timeout=timeout)
        self._thread = None

    def wake(self) -> None:
        """End a wait between cycles now (an emergency stop, a new command)."""
        self._wake.set()

    def call(self, fn: Callable[[], object], timeout: float = 10.0, where: str = "the bus"):
        """Run fn on the worker thread between cycles and return its result (or raise its
        exception). Without a running worker, or from the worker itself, fn runs here."""
        if not self.running or self.on_worker_thread():
            return fn()
        box: dict = {}
        done = threading.Event()
        self._commands.put((fn, box, done))
        self._wake.set()
        if not done.wait(timeout):
            raise HardwareError(f"{where}: the bus thread did not respond")
        if "error" in box:
            raise box["error"]
        return box.get("result")

    def _run_commands(self) -> None:
        if self._commands.empty():
            return
        if self.realtime_priority is not None:
            set_thread_priority(None)
        try:
            while True:
                try:
                    fn, box, done = self._commands.get_nowait()
                except queue.Empty:
                    return
                try:
                    box["result"] = fn()
                except BaseException as exc:  # handed to the caller
                    box["error"] = exc
                finally:
                    done.set()
        finally:
            if self.realtime_priority is not None:
                set_thread_priority(self.realtime_priority)

    def _count(self, start: float, end: float) -> None:
        self.last_cycle_s = end - start
        self.cycles += 1
        if self.first_cycle_at is None:
            self.first_cycle_at = end
        self.last_cycle_at = end
        w = self._window
        w.append(end)
        if len(w) > RATE_WINDOW:
            del w[: RATE_WINDOW // 2]
        if len(w) > 1:
            span = w[-1] - w[0]
            if span > 0:
                self.cycle_hz = (len(w) - 1) / span

    def _loop(self, cycle, active, after_cycle) -> None:
        if self.realtime_priority is not None:
            set_thread_priority(self.realtime_priority)
        elif self.rate_hz > 0:
            request_short_slice()
        period = 1.0 / self.rate_hz if self.rate_hz > 0 else 0.0
        clock = self.clock
        next_t = due = clock()
        while not self._stopping:
            self._run_commands()
            if self._stopping:
                break
            if not active():
                if self._wake.wait(0.05):
                    self._wake.clear()
                next_t = due = clock()
                continue
            start = clock()
            self.last_cycle_due = due if period else None
            if next_t < start - period:
                next_t = start  # late (a command ran, or the machine is busy): from now on
            self.last_cycle_started_at = start
            cycle(start, next_t + period if period else None)
            self._count(start, clock())
            if after_cycle is not None:
                after_cycle()
            if not period:
                continue
            next_t += period
            due = next_t
            now = clock()
            if next_t < now - period:
                next_t = now  # overran: drop missed cycles instead of bursting
            spin = SPIN_S if self.realtime_priority is not None else 0.0
            while not self._stopping:
                delay = next_t - clock()
                if delay <= spin:
                    self._spin_until(next_t)
                    break
                if self._wake.wait(delay - spin):
                    self._wake.clear()
                    self._run_commands()

    def _spin_until(self, t: float) -> None:
        clock = self.clock
        end = time.perf_counter() + SPIN_S  # (a clock that stands still ends it too)
        while clock() < t and time.perf_counter() < end:
            pass
