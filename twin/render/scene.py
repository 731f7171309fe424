"""What a frame draws, gathered from the ECS World: camera, lights, rigs and meshes."""

from __future__ import annotations

import numpy as np

from twin.ecs import World
from twin.render.components import Ghost, Hidden, Stage
from twin.render.renderer import Lighting, RigDraw, View
from twin.scene import Camera, Light, LightKind, Rig, update_camera


def _mesh_components():
    from twin.assets import Material, MeshRef

    return MeshRef, Material


class SceneIndex:
    """What a frame draws, planned once per change of the World (its structure, or
    any Material): which meshes belong to which rig, and the rigs grouped by
    skeleton, meshes, material values and ghost. A frame then computes each group's
    skinning matrices in one call from its RigBatch, with no loop over rigs."""

    def __init__(self) -> None:
        self._version: int | None = None
        self._world_id: int | None = None
        self._meshes: dict[int, list] = {}
        self._plan_key: tuple[int, int, int] | None = None
        self._plan: list[tuple] = []

    def meshes(self, world: World) -> dict[int, list]:
        if self._version == world.hierarchy_version and self._world_id == id(world):
            return self._meshes
        MeshRef, _ = _mesh_components()
        by_rig: dict[int, list] = {}
        for e, ref in world.query(MeshRef):
            rig_e = getattr(ref, "rig", None)
            if rig_e is None:
                rig_e = e
                while rig_e is not None and not world.has(rig_e, Rig):
                    rig_e = world.parent(rig_e)
            if rig_e is None:
                continue
            by_rig.setdefault(int(rig_e), []).append(e)
        self._meshes = by_rig
        self._version = world.hierarchy_version
        self._world_id = id(world)
        return by_rig

    def _build_plan(self, world: World) -> None:
        from twin.render.renderer import MaterialParams
        from twin.scene.batch import rig_batches

        MeshRef, Material = _mesh_components()
        batches = rig_batches(world)
        mesh_entities = self.meshes(world)
        groups: dict[tuple, tuple] = {}
        for e, rig in world.query(Rig):
            if world.has(e, Hidden):
                continue
            items = []
            for me in mesh_entities.get(int(e), ()):
                ref = world.get(me, MeshRef)
                material = world.try_get(me, Material)
                if material is None:
                    material = getattr(ref, "material", None)
                items.append((ref.mesh, material))
            if not items:
                continue
            ghost = world.try_get(e, Ghost)
            batch = batches[id(rig.skeleton)]
            key = (
                id(batch),
                tuple((id(mesh), MaterialParams.of(m).key()) for mesh, m in items),
                None if ghost is None else id(ghost),
            )
            g = groups.setdefault(key, (batch, [], items, ghost))
            g[1].append(batch.rows[e])
        self._plan = []
        for batch, rows, items, ghost in groups.values():
            rows = np.array(rows)
            whole = len(rows) == len(batch) and bool(np.all(rows == np.arange(len(batch))))
            self._plan.append((batch, None if whole else rows, items, ghost))
        self._plan_key = (id(world), world.version, Material.changes)

    def rig_draws(self, world: World) -> list[RigDraw]:
        """One RigDraw per group: skinning (instances, J, 4, 4) of its rigs."""
        _, Material = _mesh_components()
        if self._plan_key != (id(world), world.version, Material.changes):
            self._build_plan(world)
        draws = []
        for batch, rows, items, ghost in self._plan:
            joints = batch.joint_world if rows is None else batch.joint_world[rows]
            skinning = batch.skeleton.skinning_matrices(joints)
            draws.append(RigDraw(skinning, items, ghost))
        return draws


def find_camera(world: World) -> Camera | None:
    for _, cam in world.query(Camera):
        return cam
    return None


def view_from_world(world: World, aspect: float) -> View:
    cam = find_camera(world)
    if cam is None:
        cam = Camera()
    cam.aspect = float(aspect)
    update_camera(cam)
    return View(cam.view, cam.proj, np.asarray(cam.eye, float))


def lighting_from_world(world: World, base: Lighting | None = None) -> Lighting:
    """The first ambient and the first point Light in the world (defaults if absent)."""
    lt = base or Lighting()
    seen_ambient = seen_point = False
    for _, light in world.query(Light):
        if light.kind == LightKind.AMBIENT and not seen_ambient:
            lt.ambient_color = np.asarray(light.color, float)
            lt.ambient_strength = float(light.intensity)
            seen_ambient = True
        elif light.kind == LightKind.POINT and not seen_point:
            lt.light_color = np.asarray(light.color, float)
            lt.light_intensity = float(light.intensity)
            lt.light_position = np.asarray(light.position, float)
            seen_point = True
    return lt


def stage_from_world(world: World) -> Stage | None:
    for _, stage in world.query(Stage):
        return stage
    return None


def scene_bounds(world: World, index: SceneIndex | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World-space box around every drawn rig's skinned vertices (CPU skinning of the
    current pose; for framing the camera, not per frame)."""
    from twin.render.renderer import lbs_reference

    index = index or SceneIndex()
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for draw in index.rig_draws(world):
        skinning = draw.skinning.reshape((-1,) + draw.skinning.shape[-3:])
        for one in skinning:
            for mesh, _ in draw.meshes:
                pos, _ = lbs_reference(mesh, one)
                lo = np.minimum(lo, pos.min(axis=0))
                hi = np.maximum(hi, pos.max(axis=0))
    if not np.all(np.isfinite(lo)):
        return np.array([-0.2, 0.0, -0.2]), np.array([0.2, 0.4, 0.2])
    return lo, hi
