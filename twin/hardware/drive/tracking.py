"""How far the arm stayed from the clip itself, not only from the goals it was sent.

The tracking error of the bus loop is goal − present: with a clip that leaves the joint
limits (driven with --clamp) or moves faster than the velocity limit, the goals are not
the clip, and that error hides how far from the clip the arm really was. ClipTracking
samples the clip at the clip time of each cycle's goals and keeps the worst distance
of the measured joints from it, per joint.

A drive starts where the arm stands and the rate limiter brings each joint onto the
clip; that approach is not an error of the run. A joint counts from the first cycle its
goal was the clip's value (rounded and clamped to the limits, as JointMap.goal_ticks)."""

from __future__ import annotations

import numpy as np

from twin.animation.clip import Clip
from twin.animation.sampler import ClipSampler
from twin.animation.units import format_value


class ClipTracking:
    """Worst |clip − measured| per servo joint, over the cycles recorded (rad or m)."""

    def __init__(self, clip: Clip, joint_map):
        self.joint_map = joint_map
        self.sampler = ClipSampler(clip, joint_map.skeleton)
        self.worst = np.zeros(len(joint_map.names))
        self.joined = np.zeros(len(joint_map.names), dtype=bool)  # its goal reached the clip
        self.cycles = 0

    def record(self, cycle) -> None:
        """One cycle (a HardwareSystem or the arm host's CycleRecord): its clip time,
        present ticks and which servos answered."""
        if cycle.animation_time is None:
            return  # the goals were a pose or a hold, not the clip
        ok = np.asarray(cycle.present_ok, dtype=bool)
        if not ok.any():
            return
        jm = self.joint_map
        pose = self.sampler.sample(cycle.animation_time)
        self.joined |= np.abs(jm.goal_ticks(pose) - np.asarray(cycle.goal_ticks)) <= 1
        use = ok & self.joined
        if not use.any():
            return
        want = jm.joint_values(pose)
        got = jm.values_from_ticks(cycle.present_ticks)
        np.maximum(self.worst, np.where(use, np.abs(want - got), 0.0), out=self.worst)
        self.cycles += 1

    def words(self) -> str:
        """'max 35.00° (base_yaw) against the clip', or '' before any cycle."""
        if not self.cycles:
            return ""
        jm = self.joint_map
        # compare joints in a common unit: a prismatic joint's servo angle
        worst = int(np.argmax(self.worst * jm.ratio))
        amount = format_value(self.worst[worst], jm.types[worst], ".2f")
        return f"max {amount} ({jm.names[worst]}) against the clip"
