"""Build a model's entities in a World: the model root (Transform + Rig), one
entity per joint (hierarchy as in the skeleton, JointRef + a GlobalTransform that
is a view into Rig.joint_world), and one entity per mesh (MeshRef + Material)."""

from __future__ import annotations

import copy

from twin.assets.components import MeshRef
from twin.assets.model import Model
from twin.ecs import World
from twin.ecs.world import EcsError, Entity
from twin.scene import GlobalTransform, JointRef, Rig, Transform


def spawn_model(
    world: World, model: Model, name: str | None = None, parent: Entity | None = None
) -> Entity:
    """Create the model's entities; returns the root entity (which has the Rig).

    Joint entities are named after their joints, mesh entities after their meshes.
    Find a joint of this model with find_joint (world.find returns the first
    entity of a name, which is ambiguous with several models)."""
    skeleton = model.skeleton
    root = world.create_entity(name or model.name, parent=parent)
    world.add(root, Transform())
    rig = world.add(root, Rig(skeleton))
    joints: list[Entity] = []
    for i, joint in enumerate(skeleton.joint_names):
        p = int(skeleton.parents[i])
        e = world.create_entity(joint, parent=root if p < 0 else joints[p])
        world.add(e, JointRef(root, i))
        world.add(e, GlobalTransform(rig.joint_world[i]))  # a view: updated in place
        joints.append(e)
    for k, mesh in enumerate(model.meshes):
        e = world.create_entity(mesh.name or f"mesh{k}", parent=root)
        world.add(e, MeshRef(model, k, root))
        world.add(e, copy.deepcopy(model.materials[mesh.material]))
    return root


def find_joint(world: World, root: Entity, joint: str) -> Entity:
    """The entity of joint (by name) below the model entity root."""
    rig = world.get(root, Rig)
    index = rig.skeleton.index(joint)
    for e in world.walk(root):
        ref = world.try_get(e, JointRef)
        if ref is not None and ref.rig == root and ref.index == index:
            return e
    raise EcsError(f"joint {joint!r} of {world.name(root)!r} has no entity")
