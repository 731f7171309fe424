"""The Entity-Component-System kernel: World, entities, components, systems in stages.

It imports nothing of twin but math (and the base error type): what a scene is made
of (transforms, rigs, cameras, lights) lives in twin.scene, above it."""

from twin.ecs.stages import SystemStage
from twin.ecs.world import EcsError, Entity, World

__all__ = ["EcsError", "Entity", "SystemStage", "World"]
