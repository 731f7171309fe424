"""A World with one model in it, as twin.app.build_scene makes it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

from twin.ecs import Entity, World

# the model's and the attached hardware's types live in layers above this one (twin.assets'
# Model, what a hardware hook returns): build_scene names them
ModelT = TypeVar("ModelT")
HardwareT = TypeVar("HardwareT")


@dataclass
class Scene(Generic[ModelT, HardwareT]):
    """A World with one model: its root (Rig) entity, the model, and the clip file
    (built by twin.app.build_scene)."""

    world: World
    rig: Entity
    model: ModelT
    clip_path: Path | None = None
    camera: Entity | None = None
    hardware: HardwareT | None = None  # what twin.app's hardware hook attached, if any
    framing: tuple | None = None  # (lo, hi) world box of the model over its clip
    # the Material components of the model's mesh entities (what the renderer draws
    # with; spawn_model gives each mesh entity its own copy)
    materials: list = field(default_factory=list)
