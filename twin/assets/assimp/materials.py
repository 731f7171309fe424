"""Materials of an aiScene: base colour, shininess (from PBR roughness r as
2 / r² − 2, the Blinn-Phong exponent of equal highlight width, clamped to 1…1000,
or the file's own shininess for non-PBR formats), and the base colour texture:
embedded, a data URI, or a file resolved relative to the model (None, with a
warning, when that file is missing)."""

from __future__ import annotations

import base64
import binascii
import ctypes
import urllib.parse
from pathlib import Path
from typing import Any

import numpy as np

from twin.assets.assimp import memory
from twin.assets.assimp.reader import ImportedScene
from twin.assets.model import Material


def read_materials(src: ImportedScene) -> list[Material]:
    """Every material of the scene, in file order (one default material when none)."""
    out = []
    for i in range(int(src.scene.mNumMaterials)):
        props = _material_props(src.scene.mMaterials[i].contents)
        name = props.get(("?mat.name", 0)) or f"material{i}"
        color = props.get(("$clr.base", 0)) or props.get(("$clr.diffuse", 0)) or [1.0] * 4
        color = list(color)[:4] + [1.0] * (4 - min(4, len(color)))
        if ("$mat.opacity", 0) in props and len(props.get(("$clr.base", 0)) or []) < 4:
            color[3] = float(props[("$mat.opacity", 0)])
        rough = props.get(("$mat.roughnessFactor", 0))
        metal = props.get(("$mat.metallicFactor", 0))
        if rough is not None:
            r = max(float(rough), 0.02)
            shininess = min(max(2.0 / (r * r) - 2.0, 1.0), 1000.0)
        else:
            shininess = float(props.get(("$mat.shininess", 0)) or 32.0)
        semantic = 12 if props.get(("$tex.file", 12)) else 1
        texture = props.get(("$tex.file", semantic))
        uv_set = int(props.get(("$tex.uvwsrc", semantic)) or 0)
        tex_path, tex_image = _texture(src, name, texture) if texture else (None, None)
        base = np.asarray(color, float)
        if not np.all(np.isfinite(base)):
            src.fail(f"material {name!r} has a NaN colour")
        out.append(
            Material(
                name=name,
                base_color=np.clip(base, 0.0, 1.0),
                shininess=float(shininess),
                texture_path=tex_path,
                texture_image=tex_image,
                uv_set=uv_set,
                metallic=float(metal) if metal is not None else 0.0,
                roughness=float(rough) if rough is not None else 0.5,
                double_sided=bool(props.get(("$mat.twosided", 0))),
            )
        )
    return out or [Material("default")]


def _texture(src: ImportedScene, material: str, ref: str) -> tuple[Path | None, bytes | None]:
    """(file, None) or (None, encoded image bytes) for a material's texture
    reference: an embedded image ("*N", or the file name of one, as GLB buffers
    and data URIs arrive from libassimp), a data URI, a path relative to the
    model, an absolute path that exists, or else the same file name next to the
    model (absolute paths from the machine that exported it)."""
    index = None
    if ref.startswith("*") and ref[1:].isdigit():
        index = int(ref[1:])
    else:
        base = _basename(ref)
        for i in range(int(src.scene.mNumTextures)):
            tex = src.scene.mTextures[i].contents
            if base and _basename(memory.text(tex.mFilename)) == base:
                index = i
                break
    if index is not None:
        if index >= int(src.scene.mNumTextures):
            src.warnings.append(f"material {material!r}: embedded texture {ref} is missing")
            return None, None
        return None, _embedded_image(src, index)
    if ref.startswith("data:"):
        try:
            head, _, data = ref.partition(",")
            blob = base64.b64decode(data) if head.endswith(";base64") else data.encode()
        except (ValueError, binascii.Error):
            src.warnings.append(f"material {material!r}: unreadable data URI texture")
            return None, None
        return None, blob
    ref = urllib.parse.unquote(ref)
    candidates = [src.path.parent / ref.replace("\\", "/")]
    candidates.append(src.path.parent / _basename(ref))
    for path in candidates:
        if path.is_file():
            if path != candidates[0]:
                src.warnings.append(
                    f"material {material!r}: texture {ref} not found; using {path.name} "
                    "next to the model"
                )
            return path.resolve(), None
    src.warnings.append(f"material {material!r}: texture {ref} not found")
    return None, None


def _embedded_image(src: ImportedScene, index: int) -> bytes:
    """An aiTexture as encoded image bytes: compressed data (PNG, JPEG, ...) as
    stored, raw BGRA texels re-encoded as PNG."""
    tex = src.scene.mTextures[index].contents
    width, height = int(tex.mWidth), int(tex.mHeight)
    if height == 0:
        return ctypes.string_at(memory.addr(tex.pcData), width)
    from io import BytesIO

    from PIL import Image

    bgra = np.frombuffer(ctypes.string_at(memory.addr(tex.pcData), 4 * width * height), np.uint8)
    rgba = bgra.reshape(height, width, 4)[..., [2, 1, 0, 3]]
    out = BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba), "RGBA").save(out, "PNG")
    return out.getvalue()


def _material_props(mat) -> dict:
    props = {}
    for i in range(int(mat.mNumProperties)):
        p = mat.mProperties[i].contents
        key = (memory.text(p.mKey), int(p.mSemantic))
        if p.mIndex != 0:
            continue
        n = int(p.mDataLength)
        v: list[Any] | str
        if p.mType == 1:
            v = list(np.frombuffer(ctypes.string_at(p.mData, n), "<f4").astype(float))
        elif p.mType == 2:
            v = list(np.frombuffer(ctypes.string_at(p.mData, n), "<f8"))
        elif p.mType == 4:
            v = list(np.frombuffer(ctypes.string_at(p.mData, n), "<i4").astype(int))
        elif p.mType == 3:
            length = ctypes.cast(p.mData, ctypes.POINTER(ctypes.c_uint32)).contents.value
            v = ctypes.string_at(memory.addr(p.mData) + 4, length).decode("utf-8", "replace")
        elif p.mType == 5 and n <= 4:  # raw bytes, e.g. glTF's doubleSided (a bool)
            v = list(ctypes.string_at(p.mData, n))
        else:
            continue
        if isinstance(v, list) and len(v) == 1:
            v = v[0]
        props[key] = v
    return props


def _basename(ref: str) -> str:
    return ref.replace("\\", "/").rsplit("/", 1)[-1]
