"""Helpers for the renderer's tests: a small synthetic skinned arm (a tube over three
bones) built from the real Skeleton and SkinnedMesh types, an independent numpy LBS,
and pixel masks."""

from __future__ import annotations

import numpy as np

from twin.animation import Skeleton
from twin.assets.model import SkinnedMesh
from twin.math import compose


def tube_skeleton() -> Skeleton:
    """root (fixed) → j1 (revolute about +Z) at y=0.1 → j2 (revolute about +Z) at y=0.2."""
    names = ["root", "j1", "j2"]
    t = np.array([[0, 0, 0], [0, 0.1, 0], [0, 0.1, 0]], float)
    world_bind = np.stack(
        [
            compose(t[:1].sum(0), [0, 0, 0, 1]),
            compose(t[:2].sum(0), [0, 0, 0, 1]),
            compose(t.sum(0), [0, 0, 0, 1]),
        ]
    )
    return Skeleton(
        names,
        [-1, 0, 1],
        t,
        np.tile([0, 0, 0, 1.0], (3, 1)),
        np.ones((3, 3)),
        np.linalg.inv(world_bind),
        ["fixed", "revolute", "revolute"],
        [[0, 0, 0], [0, 0, 1], [0, 0, 1]],
    )


def tube_mesh(radius=0.025, height=0.3, rings=24, segments=16) -> SkinnedMesh:
    """A capped-less tube from y=0 to y=height, weights blending between bones near
    each joint (two influences), uv = (angle, height)."""
    ys = np.linspace(0.0, height, rings + 1)
    ph = np.linspace(0.0, 2 * np.pi, segments + 1)
    Y, P = np.meshgrid(ys, ph, indexing="ij")
    pos = np.stack([radius * np.cos(P), Y, radius * np.sin(P)], -1).reshape(-1, 3)
    nrm = np.stack([np.cos(P), np.zeros_like(P), np.sin(P)], -1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), Y / height], -1).reshape(-1, 2)
    y = pos[:, 1]
    # bone 0 below 0.1, bone 1 from 0.1 to 0.2, bone 2 above; 2 cm blends at joints
    b1 = np.clip((y - 0.09) / 0.02, 0, 1)
    b2 = np.clip((y - 0.19) / 0.02, 0, 1)
    w0, w1, w2 = 1 - b1, b1 - b2, b2
    weights = np.stack([w0, w1, w2, np.zeros_like(y)], -1)
    joints = np.tile(np.array([0, 1, 2, 0], np.int32), (len(pos), 1))
    idx = []
    n = segments + 1
    for r in range(rings):
        for s in range(segments):
            a, b = r * n + s, r * n + s + 1
            c, d = a + n, b + n
            idx += [(a, c, b), (b, c, d)]
    return SkinnedMesh(
        "tube",
        pos.astype(np.float32),
        nrm.astype(np.float32),
        uv.astype(np.float32),
        joints,
        weights.astype(np.float32),
        np.array(idx, np.uint32),
        0,
    )


def numpy_lbs(mesh, skinning):
    """Independent linear blend skinning reference: a loop over the 4 influence slots."""
    s = np.asarray(skinning, np.float64)
    p = np.asarray(mesh.positions, np.float64)
    n = np.asarray(mesh.normals, np.float64)
    ph = np.concatenate([p, np.ones((len(p), 1))], 1)
    normal_mats = np.linalg.inv(s[:, :3, :3]).transpose(0, 2, 1)
    out_p = np.zeros((len(p), 4))
    out_n = np.zeros((len(p), 3))
    for k in range(4):
        j = np.asarray(mesh.joints)[:, k]
        w = np.asarray(mesh.weights, np.float64)[:, k : k + 1]
        out_p += w * np.einsum("vij,vj->vi", s[j], ph)
        out_n += w * np.einsum("vij,vj->vi", normal_mats[j], n)
    return out_p[:, :3], out_n


def arm_mask(img, background, tol=10):
    """Pixels that differ from a uniform background colour."""
    diff = np.abs(img[..., :3].astype(int) - np.asarray(background[:3], int)).max(-1)
    return diff > tol
