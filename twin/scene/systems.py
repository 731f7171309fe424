"""Core systems: transforms (scene graph and rigs) and cameras."""

from __future__ import annotations

import numpy as np

from twin.animation.skeleton import Pose
from twin.ecs.stages import SystemStage
from twin.ecs.world import World
from twin.math import compose, look_at, orthographic, perspective
from twin.scene.batch import RigBatch, rig_batches, transform_rows
from twin.scene.components import Camera, GlobalTransform, JointRef, Projection, Rig, Transform


class TransformSystem:
    """World matrices top-down: world(child) = world(parent) × local(child).

    Rig joints are computed for the whole skeleton at once, level by level, after
    their model entity's world matrix is known: the rigs of one skeleton in one call
    (a RigBatch), writing straight into their joint_world views. The walk is planned
    once per change of the World's structure: an entity without a Transform shares
    its parent's matrix (nothing to compute), top-level entities are one vectorised
    assignment, and only entities below another with a Transform are walked."""

    order = SystemStage.TRANSFORM

    def update(self, world: World, dt: float) -> None:
        cached = world.resources.get(_PLANS_KEY)
        if cached is None or cached.version != world.version:
            cached = world.resources[_PLANS_KEY] = _TransformPlan(world)
        cached.run()


# one step of the walk: the entity's world matrix, its slot in the local rows (-1: none
# to compute), its parent's world matrix, and the rig whose joints it needs now
_PlanStep = tuple[GlobalTransform, int, GlobalTransform | None, Rig | None]

# one plan per World, shared by every TransformSystem on it: the plan points
# components at its arrays, so two systems with plans of their own would each leave
# the other writing arrays nobody reads
_PLANS_KEY = "scene.transform_plan"


class _TransformPlan:
    """What the TransformSystem does each frame for one World at one version."""

    def __init__(self, world: World) -> None:
        # components first (adding them changes the World's version), then the batches
        for e in world.walk():
            if world.try_get(e, GlobalTransform) is None:
                world.add(e, GlobalTransform())
        batches = rig_batches(world)  # binds every rig's arrays to its batch
        for e, ref in world.query(JointRef):
            rig = world.try_get(ref.rig, Rig)
            if rig is not None:  # a view of its rig's joint matrices
                world.get(e, GlobalTransform).matrix = rig.joint_world[ref.index]
        # entities hanging below a joint need their rig's joints during the walk; rigs
        # with none are batched after it (one forward-kinematics call per skeleton)
        needs_joints: set[int] = set()
        for e, ref in world.query(JointRef):
            if any(not world.has(c, JointRef) for c in world.children(e)):
                needs_joints.add(int(ref.rig))
        plan: list[_PlanStep] = []
        locals_: list[Transform] = []
        top_slots: list[int] = []
        top_globs: list[GlobalTransform] = []
        for e in world.walk():
            if world.has(e, JointRef):
                continue
            glob = world.get(e, GlobalTransform)
            local = world.try_get(e, Transform)
            parent = world.parent(e)
            rig = world.try_get(e, Rig)
            now = rig is not None and int(e) in needs_joints
            if local is None:
                glob.matrix = (
                    world.get(parent, GlobalTransform).matrix if parent is not None else np.eye(4)
                )
                if now:
                    plan.append((glob, -1, None, rig))
                continue
            slot = len(locals_)
            locals_.append(local)
            if parent is None:
                top_slots.append(slot)
                top_globs.append(glob)
                if now:
                    plan.append((glob, -1, None, rig))
            else:
                plan.append((glob, slot, world.get(parent, GlobalTransform), rig if now else None))
        self._top = np.zeros((len(top_slots), 4, 4))
        for i, glob in enumerate(top_globs):
            glob.matrix = self._top[i]
        self._top_slots = np.array(top_slots, dtype=np.intp)
        self._plan, self._locals = plan, locals_
        self._rows = transform_rows(world, locals_)
        top_row = {id(glob): i for i, glob in enumerate(top_globs)}
        self._fk: list[tuple[RigBatch, np.ndarray, np.ndarray | list[np.ndarray], bool]] = []
        for batch in batches.values():
            rows = [i for i, e in enumerate(batch.entities) if e not in needs_joints]
            if not rows:
                continue
            globs = [world.get(batch.entities[i], GlobalTransform) for i in rows]
            top = [top_row.get(id(g), -1) for g in globs]
            # top-level model entities (the usual case): their roots are rows of _top
            roots = np.array(top) if min(top) >= 0 else [g.matrix for g in globs]
            self._fk.append((batch, np.array(rows), roots, len(rows) == len(batch)))
        self.version = world.version

    def run(self) -> None:
        if self._locals:
            trs = self._rows
            scales = None if np.all(trs.scales == 1.0) else trs.scales
            local = compose(trs.translations, trs.rotations, scales)
            self._top[...] = local[self._top_slots]
        for glob, slot, parent_glob, rig in self._plan:
            if slot >= 0:
                assert parent_glob is not None  # a planned slot always has a parent
                np.matmul(parent_glob.matrix, local[slot], out=glob.matrix)
            if rig is not None:
                rig.skeleton.world_matrices(rig.pose, root=glob.matrix, out=rig.joint_world)
        for batch, rows, root_source, whole in self._fk:
            if isinstance(root_source, np.ndarray):
                roots = self._top[root_source][:, None]
            else:
                roots = np.stack(root_source)[:, None]
            sk = batch.skeleton
            if whole:
                sk.world_matrices(batch.pose, root=roots, out=batch.joint_world)
            else:
                p = batch.pose
                pose = Pose(p.translations[rows], p.rotations[rows], p.scales[rows])
                batch.joint_world[rows] = sk.world_matrices(pose, root=roots)


class CameraSystem:
    """View and projection matrices of every Camera, in place on the component."""

    order = SystemStage.CAMERA

    def update(self, world: World, dt: float) -> None:
        for _, cam in world.query(Camera):
            update_camera(cam)


def update_camera(cam: Camera) -> None:
    """cam.view and cam.proj from its eye, target, up and lens; recomputed only when
    one of those changed since the last call (the renderer calls it every frame)."""
    key = (
        cam.projection,
        float(cam.fovy),
        float(cam.aspect),
        float(cam.near),
        float(cam.far),
        float(cam.ortho_height),
        *np.asarray(cam.eye, float).tolist(),
        *np.asarray(cam.target, float).tolist(),
        *np.asarray(cam.up, float).tolist(),
    )
    if key == cam.computed_from:
        return
    cam.view = look_at(cam.eye, cam.target, cam.up)
    if cam.projection == Projection.PERSPECTIVE:
        cam.proj = perspective(cam.fovy, cam.aspect, cam.near, cam.far)
    elif cam.projection == Projection.ORTHOGRAPHIC:
        cam.proj = orthographic(cam.ortho_height, cam.aspect, cam.near, cam.far)
    else:
        raise ValueError(f"unknown camera projection {cam.projection!r}")
    cam.computed_from = key
