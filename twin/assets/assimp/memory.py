"""Reading libassimp's structs from memory: whole arrays at a time with numpy,
instead of pyassimp's per-element conversion."""

from __future__ import annotations

import ctypes

import numpy as np

#: aiFace: mNumIndices, then the pointer to its indices.
FACE = np.dtype({"names": ["n", "p"], "formats": ["<u4", "<u8"], "offsets": [0, 8], "itemsize": 16})
#: aiVertexWeight.
WEIGHT = np.dtype([("v", "<u4"), ("w", "<f4")])
#: aiVectorKey (time, value, interpolation).
VECTOR_KEY = np.dtype(
    {
        "names": ["t", "v", "i"],
        "formats": ["<f8", ("<f4", 3), "<i4"],
        "offsets": [0, 8, 20],
        "itemsize": 24,
    }
)
#: aiQuatKey (time, value (w, x, y, z), interpolation).
QUAT_KEY = np.dtype(
    {
        "names": ["t", "v", "i"],
        "formats": ["<f8", ("<f4", 4), "<i4"],
        "offsets": [0, 8, 24],
        "itemsize": 32,
    }
)


def addr(ptr) -> int:
    """The address a ctypes pointer holds (0 for NULL)."""
    return ctypes.cast(ptr, ctypes.c_void_p).value or 0


def text(s) -> str:
    """An aiString as str."""
    return bytes(s.data[: s.length]).decode("utf-8", "replace")


def matrix(m) -> np.ndarray:
    """An aiMatrix4x4 as a (4, 4) float array."""
    return (
        np.frombuffer(ctypes.string_at(ctypes.addressof(m), 64), np.float32)
        .reshape(4, 4)
        .astype(float)
    )


def array(ptr, dtype, count: int) -> np.ndarray:
    """count items of dtype at ptr, copied (empty for NULL or count ≤ 0)."""
    where = addr(ptr)
    if not where or count <= 0:
        return np.zeros(0, dtype)
    dtype = np.dtype(dtype)
    return np.frombuffer(ctypes.string_at(where, dtype.itemsize * count), dtype).copy()


def triangle_indices(ptrs: np.ndarray) -> np.ndarray:
    """(M, 3) uint32 from M pointers to 3 indices each (aiFace.mIndices).

    libassimp allocates each face's indices separately, mostly a few bytes apart.
    Runs of faces whose pointers ascend by at most one page (4096 bytes) are read
    as one block: every byte between two such allocations lies on the page of one
    of them, so the read stays inside mapped memory. Other faces are read alone."""
    if not len(ptrs):
        return np.zeros((0, 3), np.uint32)
    p = ptrs.astype(np.int64)
    step = np.diff(p)
    breaks = np.flatnonzero((step <= 0) | (step > 4096)) + 1
    out = np.empty((len(p), 3), np.uint32)
    lanes = np.arange(12)
    for lo, hi in zip(
        np.concatenate([[0], breaks]), np.concatenate([breaks, [len(p)]]), strict=True
    ):
        base = int(p[lo])
        block = np.frombuffer(ctypes.string_at(base, int(p[hi - 1]) - base + 12), np.uint8)
        picked = block[(p[lo:hi] - base)[:, None] + lanes]
        out[lo:hi] = picked.reshape(-1).view("<u4").reshape(-1, 3)
    return out


def metadata(ptr, structs) -> dict:
    """aiMetadata → dict; nested metadata whose keys all repeat the parent key
    (how the glTF importer stores JSON arrays) becomes a list."""
    if not addr(ptr):
        return {}
    m = ptr.contents
    out: dict = {}
    for i in range(m.mNumProperties):
        key = text(m.mKeys[i])
        out[key] = _meta_value(m.mValues[i], structs, key)
    return out


def _meta_value(entry, structs, key):
    t, p = entry.mType, entry.mData
    if not p:
        return None
    scalar = {
        0: ctypes.c_bool,
        1: ctypes.c_int32,
        2: ctypes.c_uint64,
        3: ctypes.c_float,
        4: ctypes.c_double,
        8: ctypes.c_int64,
        9: ctypes.c_uint32,
    }
    if t in scalar:
        return ctypes.cast(p, ctypes.POINTER(scalar[t])).contents.value
    if t == 5:
        return text(ctypes.cast(p, ctypes.POINTER(structs.String)).contents)
    if t == 6:
        v = ctypes.cast(p, ctypes.POINTER(structs.Vector3D)).contents
        return [v.x, v.y, v.z]
    if t == 7:
        sub = ctypes.cast(p, ctypes.POINTER(structs.Metadata)).contents
        keys = [text(sub.mKeys[i]) for i in range(sub.mNumProperties)]
        values = [_meta_value(sub.mValues[i], structs, k) for i, k in enumerate(keys)]
        if keys and all(k == key for k in keys):
            return values
        return dict(zip(keys, values, strict=True))
    return None
