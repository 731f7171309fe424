"""Bone packing, with no GL: skinning matrices as the bone texture's rows, each rig's
first row in a frame's texture, the bone-weight view's palette, and linear blend
skinning in numpy (the reference the GPU's skinning is tested against).
"""

from __future__ import annotations

import colorsys
from typing import NamedTuple

import numpy as np

from twin.render.frame import RigDraw

BONE_TEXELS = 8  # per bone row: 4 columns of S, 3 columns of its normal matrix, 1 spare
PALETTE_SIZE = 32


def weight_palette(n: int = PALETTE_SIZE) -> np.ndarray:
    """Distinct colours (n, 3) for the bone-weight view; joint j uses colour j % 32."""
    hues = (np.arange(n) * 0.618033988749895 + 0.05) % 1.0
    return np.array([colorsys.hsv_to_rgb(h, 0.75, 0.95) for h in hues], dtype=np.float32)


def pack_bones(skinning: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Bone matrices (N, 4, 4) → texture rows (N, 8, 4) float32: the 4 columns of S,
    then the 3 columns of the inverse-transpose of its upper 3×3 (the normal matrix).

    Where that 3×3 is a rotation times a uniform scale s (rigid bones), the normal
    matrix is S3 / s², so no inverse is computed: texel 0's w (S[3, 0], 0 for an
    affine S) holds 1/s² and the shader scales S3 by it; elsewhere it is 0 and the
    shader reads texels 4..6."""
    s = np.asarray(skinning, dtype=np.float64)
    n = s.shape[0]
    if out is None:
        out = np.zeros((n, BONE_TEXELS, 4), dtype=np.float32)
    out[:, 0:4, :] = np.swapaxes(s, 1, 2)
    a = s[:, :3, :3]
    # AᵀA is s² I for a scaled rotation: its entries are dot products of A's columns,
    # computed on the entries as contiguous rows (e[i, j] = A_ij of every bone), not
    # with a 3×3 matmul per bone
    e = np.empty((3, 3, n))
    np.copyto(e, a.transpose(1, 2, 0))
    squares = np.multiply(e, e)
    lengths = squares.sum(axis=0)  # (AᵀA)_jj
    scale2 = lengths.sum(axis=0) / 3.0
    products = np.multiply(e, e[:, [1, 2, 0]]).sum(axis=0)  # (AᵀA)_01, _12, _20
    np.subtract(lengths, scale2, out=lengths)
    off = np.maximum(np.abs(lengths).max(axis=0), np.abs(products).max(axis=0))
    iso = (off <= 1e-6 * scale2) & (scale2 > 1e-30)
    out[:, 0, 3] = np.where(iso, 1.0 / np.where(iso, scale2, 1.0), 0.0)
    general = np.flatnonzero(~iso)
    if len(general):
        g = a[general]
        try:
            inv = np.linalg.inv(g)
        except np.linalg.LinAlgError:
            inv = np.linalg.pinv(g)
        # columns of inv(A)^T are the rows of inv(A)
        out[general, 4:7, :3] = inv
        out[general, 4:7, 3] = 0.0
    return out


class BoneLayout(NamedTuple):
    """A frame's rigs in one bone texture: each rig's first row, every bone matrix in
    row order (M, 4, 4), and each instance's first bone's position (the floor's extent)."""

    bases: list[int]
    matrices: np.ndarray
    roots: np.ndarray


def bone_layout(rigs: list[RigDraw]) -> BoneLayout:
    """Where every rig's bones go in the frame's bone texture, rig after rig."""
    counts = [r.instances * r.joints for r in rigs]
    bases = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int).tolist() if rigs else []
    if not sum(counts):
        return BoneLayout(bases, np.zeros((0, 4, 4)), np.zeros((0, 3)))
    flat = [r.skinning.reshape(-1, 4, 4) for r in rigs]
    matrices = np.concatenate(flat) if len(flat) > 1 else flat[0]
    roots = [m.reshape(-1, r.joints, 4, 4)[:, 0, :3, 3] for m, r in zip(flat, rigs, strict=True)]
    return BoneLayout(bases, matrices, np.concatenate(roots))


def lbs_reference(mesh, skinning: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear blend skinning in numpy (float64): positions and unnormalised normals."""
    s = np.asarray(skinning, dtype=np.float64)
    j = np.asarray(mesh.joints).astype(np.int64)
    w = np.asarray(mesh.weights, dtype=np.float64)
    p = np.asarray(mesh.positions, dtype=np.float64)
    n = np.asarray(mesh.normals, dtype=np.float64)
    blended = np.einsum("vk,vkij->vij", w, s[j])  # (V, 4, 4)
    pos = np.einsum("vij,vj->vi", blended[:, :3, :3], p) + blended[:, :3, 3]
    normal_mats = np.swapaxes(np.linalg.inv(s[:, :3, :3]), 1, 2)
    nb = np.einsum("vk,vkij->vij", w, normal_mats[j])
    nrm = np.einsum("vij,vj->vi", nb, n)
    return pos, nrm
