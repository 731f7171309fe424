"""The arm's brushed-aluminium texture, and a PNG writer with reproducible bytes.

The noise comes from the raw 64-bit stream of numpy's PCG64 bit generator (whose
output is fixed for a seed, unlike Generator methods, which may change between
numpy releases) and is shaped with plain sums. The PNG is written here rather
than by Pillow so the bytes do not depend on the zlib (or zlib-ng) build a Pillow
wheel carries: image rows go into stored (uncompressed) deflate blocks, whose
format is fully fixed; only CRC-32 and Adler-32 come from the zlib module, and
those are plain checksums. Pillow reads the result (the tests check)."""

from __future__ import annotations

import struct
import zlib

import numpy as np

SEED = 20240611
SIZE = 256


def _uniform(seed: int, shape) -> np.ndarray:
    raw = np.random.PCG64(seed).random_raw(int(np.prod(shape)))
    return ((raw >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)).reshape(shape)


def _box_blur_rows(a: np.ndarray, width: int) -> np.ndarray:
    """Circular moving average of length width along axis 1 (cumulative sums)."""
    pad = np.concatenate([a[:, -width:], a, a[:, :width]], axis=1)
    c = np.cumsum(pad, axis=1)
    half = width // 2
    n = a.shape[1]
    idx = np.arange(n) + width
    return (c[:, idx + half] - c[:, idx - half - 1]) / (2 * half + 1)


def brushed_aluminium(size: int = SIZE, seed: int = SEED) -> np.ndarray:
    """(size, size, 3) uint8: fine streaks along x, slow variation across rows."""
    fine = _uniform(seed, (size, size))
    streak = _box_blur_rows(fine, 41)
    streak = (streak - 0.5) * 6.0  # blur shrinks the spread; bring it back
    rows = _uniform(seed + 1, (size, 1))
    rows = (rows + np.roll(rows, 1, axis=0) + np.roll(rows, -1, axis=0)) / 3.0 - 0.5
    grain = (fine - 0.5) * 0.03
    value = 0.78 + 0.06 * streak + 0.08 * rows + grain
    tint = np.array([0.985, 0.99, 1.0])
    rgb = np.clip(value[..., None] * tint, 0.0, 1.0)
    return np.round(rgb * 255.0).astype(np.uint8)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data))
        + kind
        + data
        + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def png_bytes(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of rgb (H, W, 3) uint8, deflate 'stored' blocks, no filter."""
    h, w, c = rgb.shape
    if c != 3 or rgb.dtype != np.uint8:
        raise ValueError("expected (H, W, 3) uint8")
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))
    blocks = []
    for start in range(0, len(raw), 65535):
        block = raw[start : start + 65535]
        final = 1 if start + 65535 >= len(raw) else 0
        blocks.append(struct.pack("<BHH", final, len(block), 0xFFFF ^ len(block)) + block)
    stream = b"\x78\x01" + b"".join(blocks) + struct.pack(">I", zlib.adler32(raw) & 0xFFFFFFFF)
    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", stream)
        + _chunk(b"IEND", b"")
    )
