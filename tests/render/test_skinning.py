"""GPU skinning read back by transform feedback against a numpy LBS reference."""

from __future__ import annotations

import numpy as np
import pytest

from tests.render.kit import numpy_lbs
from twin.math import compose, quat_from_axis_angle, quat_normalize
from twin.render.renderer import Renderer, pack_bones


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    r = Renderer(gl_ctx, size=(32, 32))
    yield r
    r.release()


def random_skinning(rng, j, scale=False):
    """scale: False (rigid), True (non-uniform), "uniform", or "mixed" (some of each)."""
    q = quat_normalize(rng.normal(size=(j, 4)))
    t = rng.uniform(-0.5, 0.5, size=(j, 3))
    s = np.ones((j, 3))
    if scale is True:
        s = rng.uniform(0.5, 1.5, size=(j, 3))
    elif scale == "uniform":
        s = np.repeat(rng.uniform(0.5, 1.5, size=(j, 1)), 3, axis=1)
    elif scale == "mixed":
        s[::2] = rng.uniform(0.5, 1.5, size=(len(s[::2]), 3))
    return compose(t, q, s)


def test_pack_bones_scales_the_bone_matrix_for_rigid_and_uniformly_scaled_bones():
    rng = np.random.default_rng(2)
    m = random_skinning(rng, 6, scale="mixed")  # bones 0, 2, 4 scaled unevenly
    m[1, :3, :3] *= 1.7  # a uniform scale
    rows = pack_bones(m)
    k = rows[:, 0, 3]
    np.testing.assert_allclose(k[[1, 3, 5]], [1 / 1.7**2, 1.0, 1.0], rtol=1e-6)
    assert (k[[0, 2, 4]] == 0).all()  # these need the inverse-transpose texels
    columns = rows[:, :4, :].copy()
    columns[:, 0, 3] = 0.0
    np.testing.assert_allclose(columns.transpose(0, 2, 1), m, atol=1e-6)
    want = np.linalg.inv(m[:, :3, :3]).transpose(0, 2, 1)
    np.testing.assert_allclose(
        m[[1, 3, 5], :3, :3] * k[[1, 3, 5], None, None], want[[1, 3, 5]], atol=1e-6
    )
    normal = rows[[0, 2, 4], 4:7, :3].transpose(0, 2, 1)
    np.testing.assert_allclose(normal, want[[0, 2, 4]], atol=1e-5)


def test_pack_bones_holds_matrix_columns_and_inverse_transpose():
    rng = np.random.default_rng(1)
    m = random_skinning(rng, 5, scale=True)
    rows = pack_bones(m)
    assert rows.shape == (5, 8, 4) and rows.dtype == np.float32
    np.testing.assert_allclose(rows[:, :4, :].transpose(0, 2, 1), m, atol=1e-6)
    normal = rows[:, 4:7, :3].transpose(0, 2, 1)  # texels are columns
    np.testing.assert_allclose(normal, np.linalg.inv(m[:, :3, :3]).transpose(0, 2, 1), atol=1e-5)


@pytest.mark.parametrize("scale", [False, True, "uniform", "mixed"])
def test_feedback_matches_numpy_lbs_for_random_bones(renderer, tube, scale):
    _, mesh, _ = tube
    rng = np.random.default_rng(7 + len(str(scale)))
    for _ in range(5):
        skinning = random_skinning(rng, 3, scale=scale)
        pos, nrm = renderer.skin_readback(mesh, skinning)
        ref_p, ref_n = numpy_lbs(mesh, skinning)
        np.testing.assert_allclose(pos, ref_p, atol=1e-4)
        np.testing.assert_allclose(nrm, ref_n, atol=1e-4)


def test_normals_are_blended_by_weight_not_overwritten(renderer, tube):
    """At a joint's blend zone the normal is the weighted mix of both bones' normals
    (the thesis overwrote it with the last influence's)."""
    skel, mesh, _ = tube
    pose = skel.rest_pose()
    pose.rotations[1] = quat_from_axis_angle([0, 0, 1], np.radians(60))
    skinning = skel.skinning_matrices(skel.world_matrices(pose))
    _, nrm = renderer.skin_readback(mesh, skinning)
    w = mesh.weights
    mixed = (w[:, 0] > 0.3) & (w[:, 1] > 0.3)
    assert mixed.any()
    r0 = skinning[0, :3, :3]
    r1 = skinning[1, :3, :3]
    expect = w[mixed, :1] * (mesh.normals[mixed] @ r0.T) + w[mixed, 1:2] * (
        mesh.normals[mixed] @ r1.T
    )
    np.testing.assert_allclose(nrm[mixed], expect, atol=1e-4)
    # and it differs from either bone's own normal
    assert np.abs(nrm[mixed] - mesh.normals[mixed] @ r1.T).max() > 0.05


def test_many_bones_beyond_128(renderer, tube):
    """The bone texture holds far more than 128 bones: a mesh bound to bones 200..202."""
    _, mesh, _ = tube
    shifted = type(mesh)(
        mesh.name,
        mesh.positions,
        mesh.normals,
        mesh.uvs,
        np.asarray(mesh.joints) + 200,
        mesh.weights,
        mesh.indices,
        0,
    )
    rng = np.random.default_rng(3)
    skinning = random_skinning(rng, 203)
    pos, _ = renderer.skin_readback(shifted, skinning)
    ref, _ = numpy_lbs(shifted, skinning)
    np.testing.assert_allclose(pos, ref, atol=1e-4)
