"""Rigs of one skeleton in contiguous arrays, so a frame handles many arms at once.

A RigBatch holds the poses (N, J, ...) and joint world matrices (N, J, 4, 4) of every
rig of one skeleton in a World; each Rig's arrays are views of its row. Sampling
writes every row in one call, forward kinematics runs once for all rows, and the
renderer reads the joint matrices of every arm as one array, with no loop over arms.
Batches are rebuilt when the World's structure changes (World.version)."""

from __future__ import annotations

import numpy as np

from twin.animation.skeleton import Pose, Skeleton
from twin.ecs.world import Entity, World
from twin.scene.components import Rig


class RigBatch:
    def __init__(self, skeleton: Skeleton, entities: list[Entity], rigs: list[Rig]) -> None:
        n, j = len(rigs), skeleton.joint_count
        self.skeleton = skeleton
        self.entities = entities
        self.rigs = rigs
        self.rows = {e: i for i, e in enumerate(entities)}
        self.pose = Pose(np.empty((n, j, 3)), np.empty((n, j, 4)), np.empty((n, j, 3)))
        self.joint_world = np.empty((n, j, 4, 4))
        for i, rig in enumerate(rigs):
            row = Pose(self.pose.translations[i], self.pose.rotations[i], self.pose.scales[i])
            rig.bind(self, row, self.joint_world[i])

    def __len__(self) -> int:
        return len(self.rigs)


_BATCHES_KEY = "scene.rig_batches"


def rig_batches(world: World) -> dict[int, RigBatch]:
    """The World's RigBatches by id(skeleton), rebuilt when its structure changed."""
    cached = world.resources.get(_BATCHES_KEY)
    if cached is not None and cached[0] == world.version:
        return cached[1]
    groups: dict[int, tuple[Skeleton, list[Entity], list[Rig]]] = {}
    for e, rig in world.query(Rig):
        g = groups.setdefault(id(rig.skeleton), (rig.skeleton, [], []))
        g[1].append(e)
        g[2].append(rig)
    batches = {k: RigBatch(sk, ents, rigs) for k, (sk, ents, rigs) in groups.items()}
    world.resources[_BATCHES_KEY] = (world.version, batches)
    return batches


class TransformRows:
    """Every Transform of a World (in the TransformSystem's order) as rows of three
    contiguous arrays; each Transform's attributes are views of its row."""

    def __init__(self, transforms: list) -> None:
        n = len(transforms)
        self.transforms = transforms
        self.translations = np.zeros((n, 3))
        self.rotations = np.zeros((n, 4))
        self.scales = np.ones((n, 3))
        for i, tr in enumerate(transforms):
            tr.bind(self.translations[i], self.rotations[i], self.scales[i])


_ROWS_KEY = "scene.transform_rows"


def transform_rows(world: World, transforms: list) -> TransformRows:
    """The World's Transforms as rows, shared by every TransformSystem of the World
    (a second system planning the same World at the same version gets the same rows,
    so neither reads arrays the other has left)."""
    cached = world.resources.get(_ROWS_KEY)
    if (
        cached is not None
        and len(cached.transforms) == len(transforms)
        and all(a is b for a, b in zip(cached.transforms, transforms, strict=True))
    ):
        return cached
    rows = TransformRows(transforms)
    world.resources[_ROWS_KEY] = rows
    return rows
