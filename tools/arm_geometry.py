"""Mesh primitives for the generated arm: rounded boxes, solids of revolution, tubes.

Every primitive returns a Part (positions, normals, uvs, triangles) in float64.
Reproducible bytes are the point, so: trigonometry comes from Python's math
module (libm) rather than numpy's SIMD kernels, transforms are written as plain
element-wise products (no BLAS, whose kernels differ per CPU), and the model
writer rounds everything to a fixed grid before storing float32."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TEXTURE_TILE = 0.05  # metres of surface per texture repeat


@dataclass
class Part:
    positions: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3)
    uvs: np.ndarray  # (N, 2)
    triangles: np.ndarray  # (M, 3) int
    bones: np.ndarray = field(default=None)  # (N, 2) int: two influences
    blend: np.ndarray = field(default=None)  # (N,) weight of bones[:, 1]

    def rigid(self, bone: int) -> Part:
        n = len(self.positions)
        self.bones = np.full((n, 2), bone, dtype=np.int64)
        self.blend = np.zeros(n)
        return self

    def transformed(self, rotation: np.ndarray, translation) -> Part:
        r = np.asarray(rotation, float)
        return Part(
            _rotate(r, self.positions) + np.asarray(translation, float),
            _rotate(r, self.normals),
            self.uvs,
            self.triangles,
            self.bones,
            self.blend,
        )


def _rotate(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([r[i, 0] * x + r[i, 1] * y + r[i, 2] * z for i in range(3)], axis=1)


def merge(parts: list[Part]) -> Part:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    return Part(
        np.concatenate([p.positions for p in parts]),
        np.concatenate([p.normals for p in parts]),
        np.concatenate([p.uvs for p in parts]),
        np.concatenate([p.triangles + o for p, o in zip(parts, offsets, strict=True)]),
        np.concatenate([p.bones for p in parts]),
        np.concatenate([p.blend for p in parts]),
    )


def dot(a, b) -> float:
    """3-vector dot product in plain float arithmetic (no BLAS)."""
    return float(a[0]) * float(b[0]) + float(a[1]) * float(b[1]) + float(a[2]) * float(b[2])


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / math.sqrt(dot(v, v))


def frame(x_axis, y_axis) -> np.ndarray:
    """Rotation matrix whose columns are x, y (orthonormalised) and x × y."""
    x = unit(x_axis)
    y = np.asarray(y_axis, float)
    y = unit(y - x * dot(x, y))
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=1)


def _grid(n_u: int, n_v: int) -> np.ndarray:
    """Two triangles per cell of an n_u × n_v vertex grid (row-major, v fastest)."""
    i, j = np.meshgrid(np.arange(n_u - 1), np.arange(n_v - 1), indexing="ij")
    a = (i * n_v + j).ravel()
    b, c, d = a + n_v, a + 1, a + n_v + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([c, b, d], 1)])


def _axis_samples(half: float, radius: float, steps: int) -> np.ndarray:
    """Coordinates along one box axis: flat middle, tan-spaced samples in the
    rounded zones so that the corner arcs get even angles."""
    inner = half - radius
    arc = [radius * math.tan(math.radians(45.0 * k / steps)) for k in range(steps + 1)]
    pos = [inner + a for a in arc]
    return np.array([-p for p in reversed(pos)] + pos)


def rounded_box(size, radius: float, steps: int = 3) -> Part:
    """Box of size (sx, sy, sz) centred at the origin, edges rounded with radius."""
    half = np.asarray(size, float) / 2.0
    radius = min(radius, float(half.min()))
    samples = [_axis_samples(h, radius, steps) for h in half]
    inner = half - radius
    parts = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            u_ax, v_ax = [(1, 2), (2, 0), (0, 1)][axis]
            if sign < 0:
                u_ax, v_ax = v_ax, u_ax
            su, sv = samples[u_ax], samples[v_ax]
            uu, vv = np.meshgrid(su, sv, indexing="ij")
            cube = np.zeros(uu.shape + (3,))
            cube[..., axis] = sign * half[axis]
            cube[..., u_ax] = uu
            cube[..., v_ax] = vv
            cube = cube.reshape(-1, 3)
            core = np.clip(cube, -inner, inner)
            off = cube - core
            length = np.sqrt(off[:, 0] ** 2 + off[:, 1] ** 2 + off[:, 2] ** 2)
            nrm = off / length[:, None]
            pos = core + nrm * radius
            uv = np.stack([pos[:, u_ax], pos[:, v_ax]], axis=1) / TEXTURE_TILE
            parts.append(Part(pos, nrm, uv, _grid(len(su), len(sv))))
    return _weld(merge_plain(parts))


def merge_plain(parts: list[Part]) -> Part:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    return Part(
        np.concatenate([p.positions for p in parts]),
        np.concatenate([p.normals for p in parts]),
        np.concatenate([p.uvs for p in parts]),
        np.concatenate([p.triangles + o for p, o in zip(parts, offsets, strict=True)]),
    )


def _weld(part: Part) -> Part:
    """Drop degenerate triangles and wind the rest counter-clockwise seen from
    outside (the side the vertex normals point to)."""
    p = part.positions
    t = part.triangles
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    area = np.sqrt(np.sum(face * face, axis=1))
    keep = area > 1e-14
    t, face = t[keep], face[keep]
    vn = part.normals[t[:, 0]] + part.normals[t[:, 1]] + part.normals[t[:, 2]]
    flip = np.sum(face * vn, axis=1) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    part.triangles = t
    return part


def revolve(runs, segments: int = 24) -> Part:
    """Solid of revolution about +Y. runs: list of profiles, each a list of (r, y)
    points going from the top centre outward and down; normals are smooth within
    a run and break between runs (sharp edges)."""
    angles = [2.0 * math.pi * k / segments for k in range(segments + 1)]
    cos_a = np.array([math.cos(a) for a in angles])
    sin_a = np.array([math.sin(a) for a in angles])
    parts = []
    v0 = 0.0
    for run in runs:
        prof = np.asarray(run, float)
        d = np.gradient(prof, axis=0)
        nr, ny = -d[:, 1], d[:, 0]
        length = np.sqrt(nr**2 + ny**2)
        nr, ny = nr / length, ny / length
        seg = np.sqrt(np.sum(np.diff(prof, axis=0) ** 2, axis=1))
        arc = v0 + np.concatenate([[0.0], np.cumsum(seg)])
        v0 = float(arc[-1])
        r, y = prof[:, 0], prof[:, 1]
        # grid: angle-major (u), profile point (v)
        pos = np.stack(
            [
                cos_a[:, None] * r[None, :],
                np.broadcast_to(y, (segments + 1, len(y))),
                -sin_a[:, None] * r[None, :],
            ],
            axis=-1,
        ).reshape(-1, 3)
        nrm = np.stack(
            [
                cos_a[:, None] * nr[None, :],
                np.broadcast_to(ny, (segments + 1, len(y))),
                -sin_a[:, None] * nr[None, :],
            ],
            axis=-1,
        ).reshape(-1, 3)
        circ = 2.0 * math.pi * max(float(r.max()), 1e-3)
        u = np.repeat(np.array(angles) / (2.0 * math.pi) * circ, len(y))
        v = np.tile(arc, segments + 1)
        uv = np.stack([u, v], axis=1) / TEXTURE_TILE
        parts.append(Part(pos, nrm, uv, _grid(segments + 1, len(y))))
    return _weld(merge_plain(parts))


def disc(radius: float, thickness: float, bevel: float, segments: int = 24) -> Part:
    """Flat cylinder about +Y centred at the origin, edges bevelled."""
    h = thickness / 2.0
    b = min(bevel, h * 0.9, radius * 0.5)
    return revolve(
        [
            [(0.0, h), (radius - b, h)],
            [(radius - b, h), (radius, h - b)],
            [(radius, h - b), (radius, -h + b)],
            [(radius, -h + b), (radius - b, -h)],
            [(radius - b, -h), (0.0, -h)],
        ],
        segments,
    )


def catmull_rom(points: np.ndarray, per_segment: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform Catmull-Rom curve through points: samples (K, 3) and their
    parameter in control-point units (K,)."""
    p = np.asarray(points, float)
    ext = np.concatenate([2 * p[:1] - p[1:2], p, 2 * p[-1:] - p[-2:-1]])
    out, param = [], []
    for i in range(len(p) - 1):
        p0, p1, p2, p3 = ext[i], ext[i + 1], ext[i + 2], ext[i + 3]
        last = i == len(p) - 2
        for k in range(per_segment + (1 if last else 0)):
            t = k / per_segment
            t2, t3 = t * t, t * t * t
            out.append(
                0.5
                * (
                    (2 * p1)
                    + (-p0 + p2) * t
                    + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2
                    + (-p0 + 3 * p1 - 3 * p2 + p3) * t3
                )
            )
            param.append(i + t)
    return np.array(out), np.array(param)


def tube(path: np.ndarray, radius: float, segments: int = 12) -> Part:
    """Tube of radius along path (K, 3) with parallel-transported frames, open ends."""
    path = np.asarray(path, float)
    tang = np.gradient(path, axis=0)
    tang /= np.sqrt(np.sum(tang * tang, axis=1, keepdims=True))
    ref = np.array([0.0, 0.0, 1.0]) if abs(tang[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tang[0], ref)
    normal = unit(normal)
    normals = [normal]
    for i in range(1, len(path)):
        n = normals[-1] - tang[i] * dot(normals[-1], tang[i])
        normals.append(unit(n))
    nrm_a = np.array(normals)
    bin_a = np.cross(tang, nrm_a)
    angles = [2.0 * math.pi * k / segments for k in range(segments + 1)]
    ca = np.array([math.cos(a) for a in angles])
    sa = np.array([math.sin(a) for a in angles])
    radial = ca[None, :, None] * nrm_a[:, None, :] + sa[None, :, None] * bin_a[:, None, :]
    pos = (path[:, None, :] + radius * radial).reshape(-1, 3)
    nrm = radial.reshape(-1, 3)
    seg = np.sqrt(np.sum(np.diff(path, axis=0) ** 2, axis=1))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.repeat(arc, segments + 1)
    v = np.tile(np.array(angles) * radius, len(path))
    uv = np.stack([u, v], axis=1) / TEXTURE_TILE
    return _weld(Part(pos, nrm, uv, _grid(len(path), segments + 1)))
