"""The latest present positions of an arm, readable from any thread, and the pose of the
whole skeleton they give (computed once per reading, on first use)."""

from __future__ import annotations

import threading

import numpy as np

from twin.animation.skeleton import Pose
from twin.hardware.drive.joint_map import JointMap


class MeasuredPositions:
    """The bus thread stores each reading; any thread reads ticks, values or the pose."""

    def __init__(self):
        self._lock = threading.Lock()
        self._ticks: np.ndarray | None = None
        self._pose: Pose | None = None

    def store(self, ticks: np.ndarray) -> None:
        with self._lock:
            self._ticks = ticks
            self._pose = None

    @property
    def ticks(self) -> np.ndarray | None:
        with self._lock:
            return None if self._ticks is None else self._ticks.copy()

    def values(self, joint_map: JointMap | None) -> np.ndarray | None:
        ticks = self.ticks
        if ticks is None or joint_map is None:
            return None
        return joint_map.values_from_ticks(ticks)

    def pose(self, joint_map: JointMap | None) -> Pose | None:
        """The whole skeleton posed from the latest present positions."""
        with self._lock:
            ticks = self._ticks
            cached = self._pose
        if ticks is None or joint_map is None:
            return None
        if cached is None:
            cached = joint_map.pose_from_ticks(ticks)
            with self._lock:
                if self._ticks is ticks:
                    self._pose = cached
        return cached
