"""What an arm last measured, readable from any thread: the joint values (rad or m), the
ticks they came from where a bus gave them, and the pose of the whole skeleton they give
(computed once per reading, on first use). Every arm handle keeps its reading here.

Also the tracking error of servos in joint units (commanded minus measured)."""

from __future__ import annotations

import threading
from typing import Protocol

import numpy as np

from twin.animation.skeleton import Pose


class JointMapping(Protocol):
    """How readings become joint values and poses (a JointMap; a remote arm's names)."""

    def values_from_ticks(self, ticks) -> np.ndarray: ...
    def pose_from_values(self, values) -> Pose: ...


class MeasuredState:
    """One thread stores each reading (ticks from a bus, or joint values from a peer); any
    thread reads ticks, values or the pose. Values and pose are cached per reading and
    mapping (a rig bound again maps the same reading anew)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reading: tuple[np.ndarray | None, np.ndarray | None] | None = None
        # (reading, mapping, its values, its pose or None until asked for)
        self._cache: tuple[object, object, np.ndarray, Pose | None] | None = None

    def store(self, ticks: np.ndarray) -> None:
        """A bus reading: present positions in ticks (J,)."""
        with self._lock:
            self._reading = (ticks, None)

    def store_values(self, values: np.ndarray) -> None:
        """A reading as joint values (J,) (rad or m), without ticks."""
        with self._lock:
            self._reading = (None, values)

    @property
    def ticks(self) -> np.ndarray | None:
        with self._lock:
            reading = self._reading
        return None if reading is None or reading[0] is None else reading[0].copy()

    def _mapped(self, mapping: JointMapping | None):
        """(reading, mapping, values, pose) of the latest reading, or None."""
        with self._lock:
            reading, cache = self._reading, self._cache
        if reading is None or (reading[1] is None and mapping is None):
            return None
        if cache is not None and cache[0] is reading and cache[1] is mapping:
            return cache
        ticks, values = reading
        if values is None:
            assert mapping is not None and ticks is not None, "checked above"
            values = mapping.values_from_ticks(ticks)
        return (reading, mapping, values, None)

    def _keep(self, cache) -> None:
        with self._lock:
            if self._reading is cache[0]:
                self._cache = cache

    def values(self, mapping: JointMapping | None) -> np.ndarray | None:
        """The latest joint values (J,), or None before a reading (or, for ticks, before a
        mapping)."""
        cache = self._mapped(mapping)
        if cache is None:
            return None
        self._keep(cache)
        return cache[2].copy()

    def pose(self, mapping: JointMapping | None) -> Pose | None:
        """The whole skeleton posed from the latest reading."""
        cache = self._mapped(mapping)
        if cache is None or mapping is None:
            return None
        if cache[3] is None:
            cache = (*cache[:3], mapping.pose_from_values(cache[2]))
            self._keep(cache)
        return cache[3]


def tracking_error(
    mapping: JointMapping | None, goal_ticks, present_ticks, present_ok, streaming: bool
) -> np.ndarray:
    """Commanded minus measured joint value (J,) in joint units (rad, m); nan where unknown:
    not streaming goals (drive running or holding), a servo that did not answer, or no
    mapping yet."""
    n = len(present_ok)
    if mapping is None or not streaming:
        return np.full(n, np.nan)
    err = mapping.values_from_ticks(goal_ticks) - mapping.values_from_ticks(present_ticks)
    return np.where(np.asarray(present_ok, dtype=bool), err, np.nan)
