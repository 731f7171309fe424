"""The visuals of a URDF robot: their materials (a visual's own or the robot's by
name, as urdfdom resolves them) and their geometry (<mesh> files through the
loader it is given, COLLADA as ROS reads it; <box>, <cylinder>, <sphere> made with
trimesh), in each visual's own frame."""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from twin.assets.model import Material, Model
from twin.assets.packages import PackageResolver
from twin.errors import ModelError

#: Loads one mesh file (STL, DAE, OBJ, ...) as a Model.
MeshLoader = Callable[[Path], Model]


class UrdfVisuals:
    """The materials and visual geometry of one robot, gathered while it is built:
    materials (the Model's list, each once), mesh files loaded once each through
    load_mesh; warnings go to the list given (the Model's)."""

    def __init__(
        self,
        path: Path,
        robot,
        resolver: PackageResolver,
        warnings: list[str],
        load_mesh: MeshLoader,
    ):
        self.path, self.robot, self.resolver = path, robot, resolver
        self.warnings = warnings
        self.load_mesh = load_mesh
        self.materials: list[Material] = []
        self._material_index: dict[tuple, int] = {}
        self._mesh_cache: dict[Path, Model] = {}

    def fail(self, message: str) -> NoReturn:
        raise ModelError(f"{self.path}: {message}")

    # materials

    def material(self, key: tuple, make) -> int:
        """Index of the material for key, made by make() the first time."""
        if key not in self._material_index:
            self._material_index[key] = len(self.materials)
            self.materials.append(make())
        return self._material_index[key]

    def named_materials(self) -> dict:
        """Materials a visual may name: the robot's, and (as urdfdom does) those a
        visual defines with a colour or texture, the first definition of a name."""
        if not hasattr(self, "_named"):
            self._named: dict[str, Any] = {}
            found = list(self.robot.materials) + [
                v.material for link in self.robot.links for v in link.visuals if v.material
            ]
            for m in found:
                if m.name and (m.color is not None or m.texture is not None):
                    self._named.setdefault(m.name, m)
        return self._named

    def urdf_material(self, visual, link: str) -> int | None:
        """Index of the visual's URDF material (None: the mesh file's own)."""
        mat = visual.material
        if mat is None:
            return None
        color = mat.color.rgba if mat.color is not None else None
        texture = mat.texture.filename if mat.texture is not None else None
        if color is None and texture is None and mat.name:
            named = self.named_materials().get(mat.name)
            if named is None:
                self.warnings.append(
                    f'<link name="{link}">: material "{mat.name}" is '
                    "not defined in the robot; mesh colours used"
                )
                return None
            color = named.color.rgba if named.color is not None else None
            texture = named.texture.filename if named.texture is not None else None
        if color is None and texture is None:
            return None
        rgba = np.ones(4) if color is None else np.asarray(color, float).reshape(-1)
        if rgba.shape != (4,) or not np.all(np.isfinite(rgba)):
            self.fail(f'<link name="{link}">: <color rgba> needs four numbers, got {color!r}')
        tex = None
        if texture:
            tex = self.resolver.resolve(texture, f'<link name="{link}"> <texture>')
        name = mat.name or f"{link}_material"
        key = ("urdf", name, tuple(np.round(rgba, 6)), str(tex))
        return self.material(
            key,
            lambda: Material(
                name, base_color=np.clip(rgba, 0.0, 1.0), shininess=32.0, texture_path=tex
            ),
        )

    # geometry

    def visual_meshes(self, visual, link: str):
        """[(name, positions, normals, uvs, indices, file material)] of one visual, in
        the visual's frame; file material: (key, Material) of a mesh file, or None."""
        g = visual.geometry
        where = f'<link name="{link}">'
        if g is None:
            self.warnings.append(f"{where}: a <visual> without <geometry> skipped")
            return []
        if g.mesh is not None:
            return self.mesh_file(g.mesh, where)
        import trimesh

        if g.box is not None:
            size = np.asarray(g.box.size, float).reshape(-1)
            if size.shape != (3,) or np.any(size <= 0):
                self.fail(f"{where}: <box size> needs three positive numbers")
            prim = trimesh.creation.box(extents=size)
        elif g.cylinder is not None:
            if not (g.cylinder.radius > 0 and g.cylinder.length > 0):
                self.fail(f"{where}: <cylinder> needs a positive radius and length")
            prim = trimesh.creation.cylinder(
                radius=g.cylinder.radius, height=g.cylinder.length, sections=32
            )
        elif g.sphere is not None:
            if not g.sphere.radius > 0:
                self.fail(f"{where}: <sphere> needs a positive radius")
            prim = trimesh.creation.uv_sphere(radius=g.sphere.radius, count=[16, 24])
        else:
            self.warnings.append(f"{where}: a <geometry> with no shape skipped")
            return []
        prim = prim.smooth_shaded  # split vertices at sharp edges: flat faces stay flat
        pos = np.asarray(prim.vertices, float)
        nrm = np.asarray(prim.vertex_normals, float)
        idx = np.asarray(prim.faces, np.uint32)
        kind = "box" if g.box is not None else "cylinder" if g.cylinder is not None else "sphere"
        return [(kind, pos, nrm, np.zeros((len(pos), 2), np.float32), idx, None)]

    def mesh_file(self, mesh, where: str):
        """[(label, positions, normals, uvs, indices, file material)] of a <mesh>
        file, scaled by its scale; each file is loaded once."""
        file = self.resolver.resolve(mesh.filename, f"{where} <mesh>")
        if file not in self._mesh_cache:
            part = self.load_mesh(file)
            if file.suffix.lower() == ".dae":
                _undo_collada_up_axis(part, file, self.warnings)
            self._mesh_cache[file] = part
        part = self._mesh_cache[file]
        scale = (
            np.ones(3)
            if mesh.scale is None
            else np.broadcast_to(np.asarray(mesh.scale, float).reshape(-1), (3,))
        )
        out = []
        for m in part.meshes:
            src = part.materials[m.material] if m.material < len(part.materials) else None
            mat = None if src is None else (("file", str(file), m.material), src)
            pos = np.asarray(m.positions, float) * scale
            nrm = np.asarray(m.normals, float) / scale
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
            idx = np.asarray(m.indices, np.uint32)
            if np.prod(np.sign(scale)) < 0:
                idx = idx[:, ::-1].copy()
            label = file.stem if len(part.meshes) == 1 else f"{file.stem}/{m.name}"
            out.append((label, pos, nrm, m.uvs, idx, mat))
        return out


_UP_AXIS = re.compile(rb"<up_axis>\s*([XYZ])_UP\s*</up_axis>")


def _undo_collada_up_axis(part: Model, file: Path, warnings: list[str]) -> None:
    """libassimp turns a Z_UP COLLADA file Y up; ROS (RViz) uses the file's own axes."""
    try:
        head = file.read_bytes()[:4096]
    except OSError:
        return
    m = _UP_AXIS.search(head)
    axis = m.group(1) if m else b"Y"
    if axis == b"Z":
        undo = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    elif axis == b"X":
        warnings.append(f"{file.name}: X_UP COLLADA is shown as libassimp orients it")
        return
    else:
        return
    for mesh in part.meshes:
        mesh.positions = (mesh.positions.astype(float) @ undo.T).astype(np.float32)
        mesh.normals = (mesh.normals.astype(float) @ undo.T).astype(np.float32)
