"""Safety between the animation and the servos.

GoalLimiter turns wanted servo positions into the goals actually sent, per cycle:

- every goal lies inside the joint's limits (integer ticks inside the angle limits);
- the change per cycle is limited by the joint's max velocity and acceleration,
  and the goal brakes in time to stop at its target without overshoot;
- after torque-on it starts from the present position (reset), so the first move
  ramps instead of jumping;
- a NaN or infinite target holds the previous goal.

Its guarantee, per joint and cycle of length dt with s = max velocity × dt in
ticks: |goal − previous goal| ≤ floor(s) when s ≥ 1 (one tick of the budget is
kept for rounding to whole ticks), and ≤ 1 tick, the resolution, when s < 1.

FaultMonitor counts consecutive failed cycles and names the servo and reason
once the count reaches the configured number."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.hardware.config import JointArrays


class GoalLimiter:
    """Clamp + velocity/acceleration limit in tick space, vectorised over joints."""

    def __init__(self, arrays: JointArrays):
        self.lo = arrays.tick_lo.astype(float)
        self.hi = arrays.tick_hi.astype(float)
        scale = np.abs(arrays.ticks_per_rad)
        self.max_velocity = arrays.max_velocity * scale  # ticks/s
        acc = arrays.max_acceleration * scale  # ticks/s²; 0 = unlimited
        self.max_acceleration = np.where(acc > 0, acc, np.inf)
        self.position: np.ndarray | None = None  # float ticks of the limited goal
        self.velocity = np.zeros_like(self.lo)  # ticks/s
        self.goal: np.ndarray | None = None  # int ticks last returned

    @property
    def ready(self) -> bool:
        return self.goal is not None

    def reset(self, present_ticks: np.ndarray) -> np.ndarray:
        """Start from the present position (at rest). Returns the first hold goal.

        A present position outside the limits starts at the nearest limit."""
        present = np.asarray(present_ticks, dtype=float)
        self.position = np.clip(present, self.lo, self.hi)
        self.velocity = np.zeros_like(self.lo)
        self.goal = np.rint(self.position).astype(np.int64)
        return self.goal.copy()

    def step(self, target_ticks: np.ndarray, dt: float) -> np.ndarray:
        """The goal (J,) int64 ticks for this cycle, moving toward target_ticks."""
        if self.position is None:
            raise RuntimeError("GoalLimiter.step before reset(present positions)")
        dt = max(float(dt), 1e-6)
        x = self.position
        target = np.asarray(target_ticks, dtype=float)
        target = np.where(np.isfinite(target), target, x)
        target = np.clip(target, self.lo, self.hi)
        s = self.max_velocity * dt
        s = np.where(s >= 1.0, s - 1.0, s)  # one tick of the budget is for rounding
        a = self.max_acceleration * dt * dt  # ticks per cycle²
        d = target - x
        dist = np.abs(d)
        with np.errstate(invalid="ignore", over="ignore"):
            # fastest speed (ticks/cycle) that can still stop within dist at a per cycle²
            brake = np.where(
                np.isfinite(a), a * (np.sqrt(0.25 + 2.0 * dist / np.where(a > 0, a, 1)) - 0.5), dist
            )
        want = np.sign(d) * np.minimum(np.minimum(dist, s), brake)
        v_prev = self.velocity * dt
        step = np.clip(want, v_prev - a, v_prev + a)
        step = np.clip(step, -s, s)
        new = np.clip(x + step, self.lo, self.hi)
        self.velocity = (new - x) / dt
        self.position = new
        self.goal = np.rint(new).astype(np.int64)
        return self.goal.copy()

    def hold(self, dt: float) -> np.ndarray:
        """Brake to a stop where the goal is (the watchdog's hold)."""
        if self.position is None:
            raise RuntimeError("GoalLimiter.hold before reset(present positions)")
        if not np.any(self.velocity):
            return self.goal.copy()
        return self.step(self.position, dt)

    def max_step_ticks(self, dt: float) -> np.ndarray:
        """The per-cycle bound this limiter guarantees, ticks (see module docstring)."""
        s = self.max_velocity * max(float(dt), 1e-6)
        return np.where(s >= 1.0, np.floor(s + 1e-9), 1.0)


@dataclass
class FaultMonitor:
    """Consecutive communication failures → a fault naming the servo and the reason."""

    max_failures: int
    consecutive: int = 0
    last: dict[str, str] = field(default_factory=dict)  # who -> reason, latest failure

    def success(self) -> None:
        self.consecutive = 0
        self.last = {}

    def failure(self, who_reasons: dict[str, str]) -> str | None:
        """Record a failed cycle; the fault message when the limit is reached, else None."""
        self.consecutive += 1
        self.last = dict(who_reasons)
        if self.consecutive >= self.max_failures:
            parts = [f"{who}: {why}" for who, why in who_reasons.items()]
            return (
                f"communication fault after {self.consecutive} consecutive failed cycles: "
                + "; ".join(parts)
            )
        return None
