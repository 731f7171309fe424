"""Components a spawned model puts on its entities (besides twin.ecs's Rig/JointRef).

A mesh entity carries MeshRef (which mesh of which model, skinned by which rig)
and its own Material (a copy of the model's, so one entity can be recoloured).
Skinned vertices come out in world space: bone matrices are
``rig.joint_world @ skeleton.inverse_bind`` (joint_world already includes the
model entity's world matrix), so the renderer must not apply the mesh entity's
GlobalTransform on top."""

from __future__ import annotations

from dataclasses import dataclass

from twin.assets.model import Material, Model, SkinnedMesh


@dataclass
class MeshRef:
    """model.meshes[mesh_index], skinned by the Rig on entity rig."""

    model: Model
    mesh_index: int
    rig: int

    @property
    def mesh(self) -> SkinnedMesh:
        return self.model.meshes[self.mesh_index]


__all__ = ["Material", "MeshRef"]
