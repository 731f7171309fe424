"""Importing rigged models in general: a second format (COLLADA), embedded
animations as Clips, the documented fallbacks, and every bad input's error."""

import math
import shutil

import numpy as np
import pytest

from tests.assets.kit import ibm_translate, strip, two_joint_model
from twin.animation import ClipSampler
from twin.assets import MAX_JOINTS, export_model, load_model
from twin.assets.gltf import GltfBuilder
from twin.errors import ModelError
from twin.math import quat_from_axis_angle, slerp


def corners(mesh, values):
    return np.asarray(values)[mesh.indices]


def test_collada_round_trip_gives_the_same_skeleton_and_weights(arm, arm_path, tmp_path):
    shutil.copytree(arm_path.parent / "textures", tmp_path / "textures")
    dae = export_model(arm_path, tmp_path / "arm.dae")
    assert dae.read_bytes().startswith(b"<?xml")
    again = load_model(dae)
    a, b = arm.skeleton, again.skeleton
    assert b.joint_names == a.joint_names
    np.testing.assert_array_equal(b.parents, a.parents)
    np.testing.assert_allclose(b.rest_translations, a.rest_translations, atol=1e-6)
    np.testing.assert_allclose(
        np.abs(np.sum(b.rest_rotations * a.rest_rotations, axis=1)), 1.0, atol=1e-6
    )
    np.testing.assert_allclose(b.rest_scales, a.rest_scales, atol=1e-6)
    np.testing.assert_allclose(b.inverse_bind, a.inverse_bind, atol=1e-6)
    by_material = {again.materials[m.material].name: m for m in again.meshes}
    assert sorted(by_material) == sorted(m.name for m in arm.materials)
    for mesh in arm.meshes:
        other = by_material[arm.materials[mesh.material].name]
        assert other.triangle_count == mesh.triangle_count
        for field in ("positions", "weights", "normals", "uvs"):
            np.testing.assert_allclose(
                corners(other, getattr(other, field)),
                corners(mesh, getattr(mesh, field)),
                atol=1e-5,
                err_msg=field,
            )
        np.testing.assert_array_equal(corners(other, other.joints), corners(mesh, mesh.joints))
    tex = {m.name: m.texture_path for m in again.materials}
    assert tex["aluminium"] == tmp_path / "textures" / "brushed_aluminium.png"  # beside the .dae
    assert again.warnings == []
    # COLLADA keeps no node extras, and animations are left out (see twin.assets.assimp.export)
    assert set(b.joint_types) == {"fixed"} and again.clips == {}


def test_embedded_animation_imports_as_a_clip_whose_samples_are_the_keys(tmp_path):
    rot_t = np.array([0.0, 0.5, 1.25, 2.0])
    rot_q = quat_from_axis_angle([0.0, 0.0, 1.0], np.array([0.0, 0.4, -0.3, 1.1]))
    pos_t = np.array([0.0, 1.0, 2.0])
    pos_v = np.array([[0.0, 1.0, 0.0], [0.1, 1.2, 0.0], [0.0, 1.0, 0.3]])
    step_t = np.array([0.0, 0.75, 1.5])
    step_q = quat_from_axis_angle([1.0, 0.0, 0.0], np.array([0.0, 0.5, -0.5]))
    path = two_joint_model(
        tmp_path / "anim.gltf",
        animation=[
            ("b", "rotation", rot_t, rot_q, "LINEAR"),
            ("b", "translation", pos_t, pos_v, "LINEAR"),
            ("a", "rotation", step_t, step_q, "STEP"),
        ],
    )
    model = load_model(path)
    clip = model.clips["anim"]
    assert set(clip.tracks) == {"a", "b"}
    assert clip.duration == pytest.approx(2.0)
    assert clip.tracks["a"].interpolation == "step"
    sampler = ClipSampler(clip, model.skeleton)
    b = model.skeleton.index("b")
    a = model.skeleton.index("a")
    f32 = np.float32
    for t, q in zip(rot_t, rot_q, strict=True):
        got = sampler.sample(float(f32(t))).rotations[b]
        assert abs(np.dot(got, q.astype(f32))) == pytest.approx(1.0, abs=1e-6)
    for t, v in zip(pos_t, pos_v, strict=True):
        np.testing.assert_allclose(sampler.sample(float(f32(t))).translations[b], v, atol=1e-6)
    # between keys: slerp for rotations, lerp for translations, hold for step
    mid = sampler.sample(0.25)
    expect = slerp(rot_q[0], rot_q[1], 0.5)
    assert abs(np.dot(mid.rotations[b], expect)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(mid.translations[b], [0.025, 1.05, 0.0], atol=1e-6)
    for t, q in ((0.7, step_q[0]), (0.8, step_q[1]), (1.49, step_q[1]), (1.6, step_q[2])):
        assert abs(np.dot(sampler.sample(t).rotations[a], q)) == pytest.approx(1.0, abs=1e-6)
    # joints the clip leaves alone keep their rest scale
    np.testing.assert_allclose(sampler.sample(1.0).scales, 1.0)


def test_mixed_step_and_linear_channels_on_one_joint(tmp_path):
    path = two_joint_model(
        tmp_path / "mixed.gltf",
        animation=[
            (
                "b",
                "rotation",
                [0.0, 1.0],
                quat_from_axis_angle([0, 0, 1.0], np.array([0.0, 1.0])),
                "LINEAR",
            ),
            ("b", "translation", [0.0, 0.5, 1.0], [[0, 1, 0], [0, 2, 0], [0, 3, 0]], "STEP"),
        ],
    )
    model = load_model(path)
    sampler = ClipSampler(model.clips["anim"], model.skeleton)
    b = model.skeleton.index("b")
    np.testing.assert_allclose(sampler.sample(0.45).translations[b], [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(sampler.sample(0.5).translations[b], [0, 2, 0], atol=1e-6)
    np.testing.assert_allclose(sampler.sample(0.99).translations[b], [0, 2, 0], atol=1e-6)
    angle = 2 * math.atan2(sampler.sample(0.5).rotations[b][2], sampler.sample(0.5).rotations[b][3])
    assert angle == pytest.approx(0.5, abs=1e-6)


def test_more_than_four_influences_keep_the_four_largest(tmp_path):
    b = GltfBuilder("twin tests")
    pos, tris = strip(rows=1)
    joints = np.tile(np.arange(8) % 6, (len(pos), 1))
    weights = np.tile([0.05, 0.3, 0.1, 0.2, 0.15, 0.2, 0.0, 0.0], (len(pos), 1))
    mesh = b.mesh("m", positions=pos, indices=tris, joints=joints, weights=weights)
    nodes = []
    for i in reversed(range(6)):
        nodes.insert(0, b.node(f"j{i}", translation=[0, 0.1, 0], children=nodes[:1]))
    b.doc["scenes"][0]["nodes"].append(nodes[0])
    skin = b.skin(nodes, ibm_translate([[0, 0.1 * (i + 1), 0] for i in range(6)]))
    b.node("m", mesh=mesh, skin=skin, root=True)
    b.write(tmp_path / "eight.gltf")
    model = load_model(tmp_path / "eight.gltf")
    m = model.meshes[0]
    np.testing.assert_allclose(
        m.weights, np.tile(np.array([0.3, 0.2, 0.2, 0.15]) / 0.85, (len(pos), 1)), atol=1e-6
    )
    assert set(m.joints[0, :3]) == {1, 3, 5} and m.joints[0, 3] == 4
    assert any("more than 4 influences" in w for w in model.warnings)


def test_model_without_bones_imports_rigid_with_one_joint(tmp_path):
    b = GltfBuilder("twin tests")
    pos, tris = strip(rows=1)
    m = b.mesh("plate", positions=pos, indices=tris)
    b.node("plate_a", mesh=m, translation=[1.0, 0.0, 0.0], root=True)
    b.node("plate_b", mesh=m, translation=[0.0, 0.0, 2.0], root=True)
    b.write(tmp_path / "rigid.gltf")
    model = load_model(tmp_path / "rigid.gltf")
    s = model.skeleton
    assert s.joint_names == ["rigid"] and s.parents.tolist() == [-1]
    assert s.joint_types == ["fixed"]
    assert len(model.meshes) == 2
    centres = sorted(tuple(np.round(mesh.positions.mean(axis=0), 6)) for mesh in model.meshes)
    assert centres == [(0.1, 1.0, 2.0), (1.1, 1.0, 0.0)]  # node transforms baked in
    for mesh in model.meshes:
        np.testing.assert_array_equal(mesh.joints, 0)
        np.testing.assert_array_equal(mesh.weights, np.tile([1, 0, 0, 0], (mesh.vertex_count, 1)))
    assert any("no bones" in w for w in model.warnings)


def test_vertices_without_weights_follow_the_mesh_nodes_joint(tmp_path):
    pos, _ = strip()
    t = np.clip(pos[:, 1] - 0.5, 0.0, 1.0)
    weights = np.stack([1 - t, t, 0 * t, 0 * t], axis=1)
    loose = pos[:, 1] > 1.7  # the top row: no weights at all
    weights[loose] = 0.0
    path = two_joint_model(tmp_path / "loose.gltf", weights=weights, mesh_parent="b")
    model = load_model(path)
    s, mesh = model.skeleton, model.meshes[0]
    b = s.index("b")
    top = mesh.positions[:, 1] > 1.7
    assert top.sum() == loose.sum()
    np.testing.assert_array_equal(mesh.joints[top, 0], b)
    np.testing.assert_array_equal(mesh.weights[top], np.tile([1, 0, 0, 0], (top.sum(), 1)))
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-6)
    # at rest they stay put; bending joint b carries them along rigidly
    pose = s.pose_from_values(np.zeros(2))
    pose.rotations[b] = quat_from_axis_angle([0, 0, 1.0], 0.5)
    sk = s.skinning_matrices(s.world_matrices(pose))[b]
    moved = mesh.positions[top] @ sk[:3, :3].T + sk[:3, 3]
    pivot = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(
        np.linalg.norm(moved - pivot, axis=1),
        np.linalg.norm(mesh.positions[top] - pivot, axis=1),
        atol=1e-6,
    )
    assert any("without weights" in w for w in model.warnings)


def test_node_extras_fill_joint_types_axes_mimic(tmp_path):
    extras = {
        "a": {"joint_type": "revolute", "axis": [0, 2, 0]},
        "b": {
            "joint_type": "prismatic",
            "axis": [1, 0, 0],
            "limits": [-0.1, 0.2],
            "mimic": {"joint": "a", "multiplier": 0.5},
        },
    }
    model = load_model(two_joint_model(tmp_path / "x.gltf", extras=extras))
    s = model.skeleton
    assert s.joint_types == ["revolute", "prismatic"]
    np.testing.assert_allclose(s.joint_axes, [[0, 1, 0], [1, 0, 0]])  # normalised
    assert s.mimic == {1: (0, 0.5)} and model.joint_limits == {"b": (-0.1, 0.2)}


@pytest.mark.parametrize(
    "extras, message",
    [
        ({"b": {"joint_type": "hinge"}}, "joint_type 'hinge'"),
        ({"b": {"joint_type": "revolute"}}, "needs 'axis'"),
        ({"b": {"joint_type": "revolute", "axis": [0, 0, 0]}}, "needs 'axis'"),
        ({"b": {"joint_type": "fixed", "mimic": {"joint": "nope"}}}, "unknown joint 'nope'"),
        ({"b": {"joint_type": "fixed", "limits": [1, -1]}}, "'limits' must be"),
    ],
)
def test_bad_joint_extras(tmp_path, extras, message):
    path = two_joint_model(tmp_path / "bad.gltf", extras=extras)
    with pytest.raises(ModelError, match=message) as err:
        load_model(path)
    assert str(path) in str(err.value)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ModelError, match=r"nope\.gltf: no such model file"):
        load_model(tmp_path / "nope.gltf")
    with pytest.raises(ModelError, match="is a folder"):
        load_model(tmp_path)
    empty = tmp_path / "empty.gltf"
    empty.write_bytes(b"")
    with pytest.raises(ModelError, match="empty.gltf: the file is empty"):
        load_model(empty)
    broken = tmp_path / "broken.gltf"
    broken.write_text('{"asset": {"version": "2.0"}, "nodes": [')
    with pytest.raises(ModelError, match=r"broken.gltf: not valid glTF JSON \(Expecting"):
        load_model(broken)
    other = tmp_path / "notes.xyz"
    other.write_text("these are not vertices\n" * 20)
    with pytest.raises(
        ModelError,
        match="notes.xyz: cannot import this file: No suitable reader .* or a corrupt file",
    ):
        load_model(other)
    bad_buffer = two_joint_model(tmp_path / "cut.gltf")
    (tmp_path / "cut.bin").write_bytes((tmp_path / "cut.bin").read_bytes()[:40])
    with pytest.raises(ModelError, match="cut.gltf: cannot import this file: .+"):
        load_model(bad_buffer)


def test_nan_data_is_refused(tmp_path):
    pos, _ = strip()
    pos[3, 1] = np.nan
    with pytest.raises(ModelError, match="nan_pos.gltf: mesh 'strip' has NaN"):
        load_model(two_joint_model(tmp_path / "nan_pos.gltf", positions=pos))
    ibm = ibm_translate([[0, 0, 0], [0, 1, 0]])
    ibm[1, 0, 0] = np.inf
    with pytest.raises(ModelError, match="nan_ibm.gltf: .*bone 'b' has NaN"):
        load_model(two_joint_model(tmp_path / "nan_ibm.gltf", ibm=ibm))
    keys = np.array([[0.0, 1.0, 0.0], [np.nan, 1.0, 0.0]])
    path = two_joint_model(
        tmp_path / "nan_key.gltf", animation=[("b", "translation", [0.0, 1.0], keys, "LINEAR")]
    )
    with pytest.raises(ModelError, match="nan_key.gltf: animation 'anim', joint 'b': NaN"):
        load_model(path)


def test_more_joints_than_the_renderer_supports(tmp_path):
    b = GltfBuilder("twin tests")
    n = MAX_JOINTS + 1
    pos, tris = strip(rows=1)
    mesh = b.mesh(
        "m",
        positions=pos,
        indices=tris,
        joints=np.tile([n - 1, 0, 0, 0], (4, 1)),
        weights=np.tile([1.0, 0, 0, 0], (4, 1)),
    )
    nodes = []
    for i in reversed(range(n)):
        nodes.insert(0, b.node(f"j{i}", translation=[0, 0.01, 0], children=nodes[:1]))
    b.doc["scenes"][0]["nodes"].append(nodes[0])
    skin = b.skin(nodes, ibm_translate([[0, 0.01 * (i + 1), 0] for i in range(n)]))
    b.node("m", mesh=mesh, skin=skin, root=True)
    b.write(tmp_path / "long.gltf")
    with pytest.raises(ModelError, match=f"long.gltf: {n} joints; .* at most {MAX_JOINTS}"):
        load_model(tmp_path / "long.gltf")


def test_points_only_is_refused(tmp_path):
    b = GltfBuilder("twin tests")
    pos, _ = strip(rows=1)
    m = b.mesh("dots", positions=pos, indices=np.arange(4), mode=0)
    b.node("dots", mesh=m, root=True)
    b.write(tmp_path / "dots.gltf")
    with pytest.raises(ModelError, match="dots.gltf: the file holds no triangle meshes"):
        load_model(tmp_path / "dots.gltf")


def test_reexport_to_gltf_keeps_the_rig_and_clip(arm, arm_path, tmp_path):
    again = load_model(export_model(arm_path, tmp_path / "copy.gltf"))
    assert again.skeleton.joint_names == arm.skeleton.joint_names
    assert again.skeleton.joint_types == arm.skeleton.joint_types
    assert again.skeleton.mimic == arm.skeleton.mimic
    assert set(again.clips["demo"].tracks) == set(arm.clips["demo"].tracks)
    with pytest.raises(ModelError, match="unknown export format"):
        export_model(arm_path, tmp_path / "copy.weird")
