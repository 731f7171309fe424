"""Core systems: transforms (scene graph and rigs) and cameras."""

from __future__ import annotations

import numpy as np

from twin.ecs.components import Camera, GlobalTransform, JointRef, Rig, Transform
from twin.ecs.world import World
from twin.math import compose, look_at, orthographic, perspective


class TransformSystem:
    """World matrices top-down: world(child) = world(parent) × local(child).

    Rig joints are computed for the whole skeleton at once, level by level, after
    their model entity's world matrix is known."""

    order = 100

    def update(self, world: World, dt: float) -> None:
        for e in world.walk():
            if world.has(e, JointRef):
                continue  # filled, as a view, by its rig
            local = world.try_get(e, Transform)
            parent = world.parent(e)
            parent_world = world.try_get(parent, GlobalTransform) if parent is not None else None
            base = parent_world.matrix if parent_world is not None else np.eye(4)
            if local is not None:
                matrix = base @ compose(local.translation, local.rotation, local.scale)
            else:
                matrix = base
            glob = world.try_get(e, GlobalTransform)
            if glob is None:
                world.add(e, GlobalTransform(matrix))
            else:
                glob.matrix[...] = matrix
            rig = world.try_get(e, Rig)
            if rig is not None:
                rig.skeleton.world_matrices(rig.pose, root=matrix, out=rig.joint_world)


class CameraSystem:
    """View and projection matrices of every Camera, in place on the component."""

    order = 150

    def update(self, world: World, dt: float) -> None:
        for _, cam in world.query(Camera):
            update_camera(cam)


def update_camera(cam: Camera) -> None:
    cam.view = look_at(cam.eye, cam.target, cam.up)
    if cam.projection == "perspective":
        cam.proj = perspective(cam.fovy, cam.aspect, cam.near, cam.far)
    elif cam.projection == "orthographic":
        cam.proj = orthographic(cam.ortho_height, cam.aspect, cam.near, cam.far)
    else:
        raise ValueError(f"unknown camera projection {cam.projection!r}")
