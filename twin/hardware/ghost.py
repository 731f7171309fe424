"""MeasuredPoseSystem: poses a second rig (the 'ghost') from what the servos report."""

from __future__ import annotations

from twin.ecs import Entity, World
from twin.ecs.stages import SystemStage
from twin.hardware.handle import ArmHandle
from twin.scene.components import Rig


class MeasuredPoseSystem:
    """Each frame, copy the arm's measured pose into the rig of entity
    `target` (order 65: after the hardware publishes, before transforms)."""

    order = SystemStage.MEASURED

    def __init__(self, hardware: ArmHandle, target: Entity):
        self.hardware = hardware
        self.target = target

    def update(self, world: World, dt: float) -> None:
        pose = self.hardware.measured_pose
        if pose is not None:
            world.get(self.target, Rig).pose.assign(pose)
