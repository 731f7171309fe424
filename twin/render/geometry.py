"""Mesh geometry prepared for the GPU, with no GL: a mesh's vertex streams in the
formats the skinning shaders read, whether its surface is closed (safe to cull), the
light marker's sphere and the floor's extent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLOOR_CORNERS = np.array([-1, -1, 1, -1, -1, 1, 1, 1], np.float32)  # a triangle strip


def closed_surface(positions, indices=None) -> bool:
    """Whether the triangles close up consistently: every edge, between vertices
    welded by position, is met once in each direction. Only then is a back face never
    seen from outside and safe to cull (an open strip or tube end shows its back)."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    if not len(p):
        return False
    tri = np.arange(len(p)) if indices is None else np.asarray(indices)
    tri = tri.reshape(-1, 3).astype(np.int64)
    size = float(np.ptp(p, axis=0).max()) or 1.0
    _, vid = np.unique(np.round(p / size * 1e6).astype(np.int64), axis=0, return_inverse=True)
    t = vid.reshape(-1)[tri]
    a = t.reshape(-1)
    b = t[:, [1, 2, 0]].reshape(-1)
    keep = a != b
    a, b = a[keep], b[keep]
    n = int(vid.max()) + 1
    return bool(np.array_equal(np.sort(a * n + b), np.sort(b * n + a)))


@dataclass
class MeshStreams:
    """A skinned mesh's vertex attributes as GL buffers take them: attribute name →
    (array, moderngl format), with defaults for what the mesh lacks, and its indices."""

    attributes: dict[str, tuple[np.ndarray, str]]
    indices: np.ndarray | None  # (I,) uint32, or None for unindexed triangles
    vertex_count: int
    max_joint: int
    closed: bool


def mesh_streams(mesh) -> MeshStreams:
    """The vertex streams of a mesh-like (positions, and optionally normals, uvs,
    joints and weights (up to 4 influences), colors and indices)."""
    positions = np.ascontiguousarray(mesh.positions, dtype=np.float32).reshape(-1, 3)
    n = positions.shape[0]
    normals = getattr(mesh, "normals", None)
    normals = np.zeros((n, 3), np.float32) if normals is None else normals
    uvs = getattr(mesh, "uvs", None)
    uvs = np.zeros((n, 2), np.float32) if uvs is None else uvs
    joints = getattr(mesh, "joints", None)
    weights = getattr(mesh, "weights", None)
    if joints is None or weights is None:
        joints = np.zeros((n, 4), np.int32)
        weights = np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1))
    colors = getattr(mesh, "colors", None)
    if colors is None:
        colors = np.ones((n, 4), np.float32)
    colors = np.asarray(colors, np.float32)
    if colors.shape[1] == 3:
        colors = np.concatenate([colors, np.ones((n, 1), np.float32)], axis=1)
    joints = np.asarray(joints).reshape(n, -1)
    weights = np.asarray(weights, np.float32).reshape(n, -1)
    if joints.shape[1] < 4:  # pad fewer influences with zero weights
        pad = 4 - joints.shape[1]
        joints = np.pad(joints, ((0, 0), (0, pad)))
        weights = np.pad(weights, ((0, 0), (0, pad)))
    indices = getattr(mesh, "indices", None)
    if indices is not None:
        indices = np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1)
    return MeshStreams(
        attributes={
            "inPosition": (positions, "3f"),
            "inNormal": (np.asarray(normals, np.float32), "3f"),
            "inUV": (np.asarray(uvs, np.float32), "2f"),
            "inJoints": (np.asarray(joints[:, :4], np.int32), "4i"),
            "inWeights": (np.ascontiguousarray(weights[:, :4]), "4f"),
            "inColor": (colors, "4f"),
        },
        indices=indices,
        vertex_count=n,
        max_joint=int(joints.max(initial=0)),
        closed=closed_surface(positions, getattr(mesh, "indices", None)),
    )


def uv_sphere(rings: int = 8, segments: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere's vertices (V, 3) and triangle indices (T, 3), for the light marker."""
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    verts = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    idx = []
    for r in range(rings):
        for s in range(segments):
            a = r * (segments + 1) + s
            b = a + segments + 1
            idx += [(a, b, a + 1), (a + 1, b, b + 1)]
    return verts.astype(np.float32), np.array(idx, np.uint32)


def floor_extent(stage, roots: np.ndarray, grid_spacing: float) -> tuple[np.ndarray, float, float]:
    """The floor's centre (3,), half size and grid spacing: the Stage's where there is
    one, else around the rigs' roots (N, 3) at y = 0 with the given spacing."""
    spacing = float(grid_spacing)
    if stage is not None:
        center = np.array([stage.center[0], stage.height, stage.center[1]], float)
        return center, float(stage.half_size), float(stage.grid_spacing)
    if len(roots):
        lo, hi = roots.min(axis=0), roots.max(axis=0)
        center = (lo + hi) / 2
        half = max(1.5, float(np.max(hi - lo)) / 2 + 1.0)
        return np.array([center[0], 0.0, center[2]]), half, spacing
    return np.zeros(3), 1.5, spacing
