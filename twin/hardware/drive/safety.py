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

import math
from dataclasses import dataclass, field

import numpy as np

from twin.hardware.config import JointArrays


class GoalLimiter:
    """Clamp + velocity/acceleration limit in tick space, joint by joint.

    An arm has a handful of joints: the bus loop's step runs on Python floats, which for
    so few is several times cheaper than numpy's per-call overhead, and gives the same
    IEEE results operation by operation. Arrays (J,) come in and go out."""

    def __init__(self, arrays: JointArrays):
        self.lo = arrays.tick_lo.astype(float)
        self.hi = arrays.tick_hi.astype(float)
        scale = np.abs(arrays.ticks_per_rad)
        self.max_velocity = arrays.max_velocity * scale  # ticks/s
        acc = arrays.max_acceleration * scale  # ticks/s²; 0 = unlimited
        self.max_acceleration = np.where(acc > 0, acc, np.inf)
        self._joints = list(
            zip(
                self.lo.tolist(),
                self.hi.tolist(),
                self.max_velocity.tolist(),
                self.max_acceleration.tolist(),
                strict=True,
            )
        )
        self._x: list[float] | None = None  # float ticks of the limited goal
        self._v = [0.0] * len(self._joints)  # ticks/s
        self._goal: list[int] | None = None  # int ticks last returned

    @property
    def ready(self) -> bool:
        return self._goal is not None

    @property
    def position(self) -> np.ndarray | None:
        """Float ticks (J,) of the limited goal; None before reset."""
        return None if self._x is None else np.array(self._x)

    @property
    def velocity(self) -> np.ndarray:
        """Ticks/s (J,) of the last step."""
        return np.array(self._v)

    @property
    def goal(self) -> np.ndarray | None:
        """Int ticks (J,) last returned; None before reset."""
        return None if self._goal is None else np.array(self._goal, dtype=np.int64)

    def reset(self, present_ticks: np.ndarray) -> np.ndarray:
        """Start from the present position (at rest). Returns the first hold goal.

        A present position outside the limits starts at the nearest limit."""
        present = np.asarray(present_ticks, dtype=float)
        self._x = np.clip(present, self.lo, self.hi).tolist()
        self._v = [0.0] * len(self._joints)
        self._goal = [round(x) for x in self._x]
        return np.array(self._goal, dtype=np.int64)

    def step(self, target_ticks, dt: float) -> np.ndarray:
        """The goal (J,) int64 ticks for this cycle, moving toward target_ticks (J,)."""
        if self._x is None:
            raise RuntimeError("GoalLimiter.step before reset(present positions)")
        dt = max(float(dt), 1e-6)
        targets = target_ticks.tolist() if isinstance(target_ticks, np.ndarray) else target_ticks
        x, v = self._x, self._v
        goal = [0] * len(x)
        for j, (lo, hi, max_v, max_a) in enumerate(self._joints):
            xj = x[j]
            target = targets[j]
            if not math.isfinite(target):
                target = xj
            target = hi if target > hi else lo if target < lo else target
            s = max_v * dt
            if s >= 1.0:
                s -= 1.0  # one tick of the budget is for rounding
            a = max_a * dt * dt  # ticks per cycle²
            d = target - xj
            dist = abs(d)
            # fastest speed (ticks/cycle) that can still stop within dist at a per cycle²
            if a == math.inf:
                brake = dist
            elif a > 0.0:
                brake = a * (math.sqrt(0.25 + 2.0 * dist / a) - 0.5)
            else:
                brake = 0.0  # a limit so small it underflows: no move
            want = dist if dist < s else s
            if brake < want:
                want = brake
            want = want if d > 0 else -want if d < 0 else 0.0
            last = v[j] * dt  # the last step: change it by at most a, then at most s
            low, high = last - a, last + a
            step = low if want < low else high if want > high else want
            step = -s if step < -s else s if step > s else step
            new = xj + step
            new = hi if new > hi else lo if new < lo else new
            v[j] = (new - xj) / dt
            x[j] = new
            goal[j] = round(new)
        self._goal = goal
        return np.array(goal, dtype=np.int64)

    def hold(self, dt: float) -> np.ndarray:
        """Brake to a stop where the goal is (the watchdog's hold)."""
        if self._x is None:
            raise RuntimeError("GoalLimiter.hold before reset(present positions)")
        if not any(self._v):
            assert self._goal is not None, "reset sets the goal with the position"
            return np.array(self._goal, dtype=np.int64)
        return self.step(self._x, dt)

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
