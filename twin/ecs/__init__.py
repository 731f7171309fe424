"""Entity-Component-System scene: World, components, core systems."""

from twin.ecs.components import Camera, GlobalTransform, JointRef, Light, Rig, Transform
from twin.ecs.systems import CameraSystem, TransformSystem, update_camera
from twin.ecs.world import EcsError, Entity, World

__all__ = [
    "Camera",
    "CameraSystem",
    "EcsError",
    "Entity",
    "GlobalTransform",
    "JointRef",
    "Light",
    "Rig",
    "Transform",
    "TransformSystem",
    "World",
    "update_camera",
]
