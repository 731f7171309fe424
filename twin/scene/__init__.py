"""The scene: transforms and their hierarchy, rigs and their batches, cameras, lights,
and the systems that animate and place them, on the ECS kernel."""

from twin.scene.animate import AnimationSystem
from twin.scene.components import (
    Camera,
    GlobalTransform,
    JointRef,
    Light,
    LightKind,
    Projection,
    Rig,
    Transform,
)
from twin.scene.systems import CameraSystem, TransformSystem, update_camera

__all__ = [
    "AnimationSystem",
    "Camera",
    "CameraSystem",
    "GlobalTransform",
    "JointRef",
    "Light",
    "LightKind",
    "Projection",
    "Rig",
    "Transform",
    "TransformSystem",
    "update_camera",
]
