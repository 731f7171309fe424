"""Re-export a model file to another format with libassimp's exporters.

Used to bring a model into the same import path through a second format (the
tests export the bundled glTF arm to COLLADA and import it again).

libassimp 5.x–6.0's COLLADA exporter writes animation samplers without their
<source> arrays, so such a file cannot be imported again ("Unable to resolve
library reference ..._matrix-input", assimp issue 2641). Animations are therefore
left out of COLLADA exports unless animations=True is asked for explicitly."""

from __future__ import annotations

import os
from pathlib import Path

from twin.assets.assimp.library import assimp
from twin.errors import ModelError

FORMATS = {
    ".dae": "collada",
    ".gltf": "gltf2",
    ".glb": "glb2",
    ".fbx": "fbx",
    ".obj": "obj",
    ".stl": "stl",
    ".ply": "ply",
    ".x": "x",
}


def export_model(src, dst, format_id: str | None = None, *, animations: bool | None = None) -> Path:
    """Import src with libassimp and export it to dst (format from dst's suffix
    unless format_id, an assimp exporter id such as 'collada', is given)."""
    src, dst = Path(src), Path(dst)
    fmt = format_id or FORMATS.get(dst.suffix.lower())
    if fmt is None:
        raise ModelError(
            f"{dst}: unknown export format; use one of "
            f"{', '.join(sorted(FORMATS))} or pass an assimp format id"
        )
    if animations is None:
        animations = fmt != "collada"
    if not src.is_file():
        raise ModelError(f"{src}: no such model file")
    lib = assimp()
    scene_ptr = lib.import_file(str(src), 0)
    if not scene_ptr:
        raise ModelError(f"{src}: cannot import this file: {lib.last_error()}")
    scene = scene_ptr.contents
    kept = scene.mNumAnimations
    try:
        if not animations:
            scene.mNumAnimations = 0  # hidden from the exporter, restored before release
        status = lib.core._assimp_lib.export(
            scene_ptr, fmt.encode("ascii"), os.fsencode(str(dst)), 0
        )
    finally:
        scene.mNumAnimations = kept
        lib.release(scene_ptr)
    if status != 0:
        raise ModelError(f"{dst}: libassimp could not export as {fmt!r}: {lib.last_error()}")
    return dst
