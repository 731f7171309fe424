"""Opening a model file with libassimp and reading its scene graph.

:func:`read_scene` imports the file (glTF JSON checked first, libassimp's structure
check dropped, with a warning, when it refuses a scene that is still usable) and
gives an :class:`ImportedScene`, which the mesh, material, rig and clip readers
share; :func:`read_nodes` flattens the node tree, parents first."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

import numpy as np

from twin.assets.assimp import memory
from twin.assets.assimp.library import Assimp, assimp
from twin.errors import ModelError

# aiProcess flags (postprocess.h)
TRIANGULATE = 0x8
GEN_SMOOTH_NORMALS = 0x40
VALIDATE_DATA_STRUCTURE = 0x400
SORT_BY_PTYPE = 0x8000
JOIN_IDENTICAL_VERTICES = 0x2
POPULATE_ARMATURE_DATA = 0x4000  # fills aiBone.mNode: bones found by node, not by name
IMPORT_FLAGS = (
    TRIANGULATE
    | JOIN_IDENTICAL_VERTICES
    | GEN_SMOOTH_NORMALS
    | VALIDATE_DATA_STRUCTURE
    | SORT_BY_PTYPE
    | POPULATE_ARMATURE_DATA
)

AI_SCENE_FLAGS_INCOMPLETE = 0x1


class ImportedScene:
    """An aiScene being read: the library, the scene struct, the file it came from,
    and the warnings noted so far (they become Model.warnings)."""

    def __init__(self, lib: Assimp, scene, path: Path, warnings: list[str]):
        self.lib, self.scene, self.path = lib, scene, path
        self.warnings = warnings

    def fail(self, message: str) -> NoReturn:
        raise ModelError(f"{self.path}: {message}")


@contextmanager
def read_scene(path: Path) -> Iterator[ImportedScene]:
    """The file's aiScene, released when the block ends; ModelError when libassimp
    cannot import it."""
    if path.suffix.lower() == ".gltf":
        _check_json(path)  # libassimp says only "no suitable reader" for broken JSON
    lib = assimp()
    scene_ptr = lib.import_file(str(path), IMPORT_FLAGS)
    reason = lib.last_error() if not scene_ptr else ""
    notes = []
    if not scene_ptr and "validation" in reason.lower():
        # libassimp's structure check refuses scenes it could still use (a glTF material
        # with a stray texture count, say): import without it and say so
        scene_ptr = lib.import_file(str(path), IMPORT_FLAGS & ~VALIDATE_DATA_STRUCTURE)
        notes.append(f"libassimp's validation failed ({reason}); imported without it")
    if not scene_ptr:
        reason = reason or "unknown error"
        if "No suitable reader" in reason:
            reason += " (not a format libassimp reads, or a corrupt file)"
        raise ModelError(f"{path}: cannot import this file: {reason}")
    try:
        scene = scene_ptr.contents
        if scene.mFlags & AI_SCENE_FLAGS_INCOMPLETE and not scene.mNumMeshes:
            raise ModelError(f"{path}: the file holds no meshes (an incomplete scene)")
        yield ImportedScene(lib, scene, path, notes)
    finally:
        lib.release(scene_ptr)


def _check_json(path: Path) -> None:
    try:
        json.loads(path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"{path}: not valid glTF JSON ({exc})") from None


class Node:
    """One aiNode: its name, local and world matrices, parent index (−1: root),
    mesh indices, metadata (glTF extras) and the address of its struct."""

    __slots__ = ("name", "local", "parent", "meshes", "extras", "world", "addr")

    addr: int  # set by read_nodes

    def __init__(self, name, local, parent, meshes, extras):
        self.name, self.local, self.parent, self.meshes, self.extras = (
            name,
            local,
            parent,
            meshes,
            extras,
        )
        self.world = None


def read_nodes(src: ImportedScene) -> list[Node]:
    """Every node of the scene, depth-first in file order (parents first)."""
    nodes: list[Node] = []
    stack = [(src.scene.mRootNode, -1)]
    while stack:
        ptr, parent = stack.pop()
        if not memory.addr(ptr):
            continue
        n = ptr.contents
        local = memory.matrix(n.mTransformation)
        name = memory.text(n.mName)
        if not np.all(np.isfinite(local)):
            src.fail(f"node {name!r} has a NaN or infinite transform")
        meshes = [int(i) for i in memory.array(n.mMeshes, "<u4", n.mNumMeshes)]
        nodes.append(
            Node(name, local, parent, meshes, memory.metadata(n.mMetadata, src.lib.structs))
        )
        me = len(nodes) - 1
        nodes[me].addr = memory.addr(ptr)
        nodes[me].world = local if parent < 0 else nodes[parent].world @ local
        children = [n.mChildren[i] for i in range(n.mNumChildren)]
        stack.extend((c, me) for c in reversed(children))
    return nodes
