"""Helpers for the asset tests: small glTF models written with the project's
writer, and a plain numpy reader of glTF accessors (independent of libassimp)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

from tests.kit import TOOLS
from twin.assets.gltf import GltfBuilder

_DTYPE = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def tool(name: str):
    """Import tools/<name>.py as a module."""
    if str(TOOLS) not in sys.path:
        sys.path.insert(0, str(TOOLS))
    spec = importlib.util.spec_from_file_location(f"tool_{name}", TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class GltfFile:
    """A .gltf + .bin read with json and numpy only."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.doc = json.loads(self.path.read_text())
        self.bin = (self.path.parent / self.doc["buffers"][0]["uri"]).read_bytes()

    def accessor(self, index: int) -> np.ndarray:
        acc = self.doc["accessors"][index]
        view = self.doc["bufferViews"][acc["bufferView"]]
        width = _WIDTH[acc["type"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        dtype = np.dtype(_DTYPE[acc["componentType"]])
        data = np.frombuffer(self.bin, dtype, acc["count"] * width, start)
        return data.reshape(acc["count"], width) if width > 1 else data.copy()

    def node(self, name: str) -> dict:
        return next(n for n in self.doc["nodes"] if n.get("name") == name)

    def mesh(self, name: str) -> dict:
        return next(m for m in self.doc["meshes"] if m["name"] == name)["primitives"][0]


def ibm_translate(points) -> np.ndarray:
    """Inverse bind matrices of joints at the given world points, unrotated."""
    pts = np.asarray(points, float)
    ibm = np.tile(np.eye(4), (len(pts), 1, 1))
    ibm[:, :3, 3] = -pts
    return ibm


def strip(height: float = 2.0, rows: int = 5):
    """A vertical strip of quads (2 columns × rows+1 rows of vertices) along +Y."""
    ys = np.linspace(0.0, height, rows + 1)
    pos = np.array([[x, y, 0.0] for y in ys for x in (0.0, 0.2)])
    tris = []
    for r in range(rows):
        a, b, c, d = 2 * r, 2 * r + 1, 2 * r + 2, 2 * r + 3
        tris += [(a, b, c), (b, d, c)]
    return pos, np.array(tris)


def two_joint_model(
    path: Path,
    *,
    weights=None,
    positions=None,
    ibm=None,
    extras=None,
    mesh_parent: str | None = None,
    animation=None,
) -> Path:
    """Joints 'a' (root, at the origin) and 'b' (at y = 1, child of a), one skinned
    strip from y = 0 to 2. weights (12, 4) against joints (a, b, 0, 0)."""
    b = GltfBuilder("twin tests")
    pos, tris = strip()
    if positions is not None:
        pos = positions
    if weights is None:
        t = np.clip(pos[:, 1] - 0.5, 0.0, 1.0)
        weights = np.stack([1 - t, t, 0 * t, 0 * t], axis=1)
    mesh = b.mesh(
        "strip",
        positions=pos,
        indices=tris,
        normals=np.tile([0.0, 0.0, 1.0], (len(pos), 1)),
        uvs=np.stack([pos[:, 0], pos[:, 1] / 2.0], axis=1),
        joints=np.tile([0, 1, 0, 0], (len(pos), 1)),
        weights=weights,
        material=b.material("paint", [0.8, 0.2, 0.1, 1.0], roughness=0.5),
    )
    child = b.node("b", translation=[0.0, 1.0, 0.0], extras=(extras or {}).get("b"))
    root = b.node("a", children=[child], root=True, extras=(extras or {}).get("a"))
    skin = b.skin([root, child], ibm if ibm is not None else ibm_translate([[0, 0, 0], [0, 1, 0]]))
    mesh_node = b.node("strip_mesh", mesh=mesh, skin=skin, root=mesh_parent is None)
    if mesh_parent is not None:
        target = root if mesh_parent == "a" else child
        b.set_children(target, b.doc["nodes"][target].get("children", []) + [mesh_node])
    if animation:
        b.animation("anim", [(child if n == "b" else root, *rest) for n, *rest in animation])
    b.write(path)
    return path
