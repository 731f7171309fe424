"""libassimp with pip alone, and the corrected pyassimp struct layout: the library
is found in the cmeel-assimp wheel, its absence is explained, and bone weights and
rotation keys read back equal the file's (while pyassimp's own layout misreads them)."""

import ctypes
import importlib.metadata
import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.assets.kit import GltfFile, two_joint_model
from twin.assets.assimp import layout as assimp_fix
from twin.assets.assimp.library import ENV_VAR, assimp, find_library
from twin.assets.assimp.selftest import check_layout
from twin.errors import ModelError
from twin.math import quat_from_axis_angle

ROT_T = [0.0, 0.5, 1.0, 1.5]
ROT_Q = quat_from_axis_angle([0.0, 0.0, 1.0], np.array([0.0, 0.3, -0.6, 0.9]))


@pytest.fixture
def animated(tmp_path):
    return two_joint_model(
        tmp_path / "anim.gltf", animation=[("b", "rotation", ROT_T, ROT_Q, "LINEAR")]
    )


def original_structs():
    """pyassimp 5.2.5's structs module as shipped (a fresh copy, unpatched)."""
    spec = importlib.util.find_spec("pyassimp")
    path = Path(spec.submodule_search_locations[0]) / "structs.py"
    spec = importlib.util.spec_from_file_location("pyassimp_structs_as_shipped", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_library_found_with_pip_alone():
    lib = assimp()
    assert lib.version >= (5, 1, 0)
    assert Path(lib.core._assimp_lib.dll._name) == lib.path  # pyassimp bound to that file
    try:
        importlib.metadata.distribution("cmeel-assimp")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("cmeel-assimp is not installed here")
    if not os.environ.get(ENV_VAR):
        assert lib.origin == "cmeel"
        assert lib.path.parent.parent.name == "cmeel.prefix"


def test_plain_pyassimp_does_not_find_the_wheels_library():
    """Why twin.assets locates the library: pyassimp alone searches system folders."""
    system = [
        p
        for d in (
            "/usr/lib",
            "/usr/lib/x86_64-linux-gnu",
            "/usr/local/lib",
            "/usr/lib/aarch64-linux-gnu",
        )
        if os.path.isdir(d)
        for p in os.listdir(d)
        if "assimp" in p.lower()
    ]
    if system or os.environ.get("LD_LIBRARY_PATH"):
        pytest.skip("a system libassimp is installed; pyassimp finds that one")
    run = subprocess.run(
        [sys.executable, "-c", "import pyassimp"], capture_output=True, text=True, timeout=60
    )
    assert run.returncode != 0 and "assimp library not found" in run.stderr


def test_no_library_explains_how_to_get_one(tmp_path):
    with pytest.raises(
        ModelError,
        match=r"libassimp not found; .*pip install cmeel-assimp"
        r".*apt install libassimp5",
    ):
        find_library([])
    fake = tmp_path / "libassimp.so"
    fake.write_bytes(b"this is not a shared library")
    with pytest.raises(ModelError, match=r"libassimp not found \(tried: .*libassimp\.so"):
        find_library([(fake, "system")])
    with pytest.raises(ModelError, match=f"{ENV_VAR}=.*libassimp.so: not a loadable libassimp"):
        find_library([(fake, "env")])


def test_env_var_names_the_library(tmp_path):
    lib = assimp()
    code = "from twin.assets.assimp.library import assimp; a = assimp(); print(a.origin, a.path)"
    env = dict(os.environ, **{ENV_VAR: str(lib.path)})
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["env", str(lib.path)]
    env[ENV_VAR] = str(tmp_path / "missing.so")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode != 0 and "missing.so: not a loadable libassimp" in out.stderr


def test_corrected_structs_have_libassimps_sizes():
    assimp()
    import pyassimp.structs as structs

    assert assimp_fix.check_sizes() == {}
    for name, size in assimp_fix.EXPECTED_SIZES.items():
        assert ctypes.sizeof(getattr(structs, name)) == size
    shipped = original_structs()
    assert ctypes.sizeof(shipped.Bone) == 1104  # 16 bytes short: no mArmature, mNode
    assert ctypes.sizeof(shipped.QuatKey) == 24  # 8 bytes short: no mInterpolation


C_PROBE = r"""
#include <stdio.h>
#include <stddef.h>
#include <assimp/scene.h>
#define F(T, f) printf("%s.%s %zu\n", #T, #f, offsetof(struct T, f))
#define S(T) printf("%s %zu\n", #T, sizeof(struct T))
int main(void) {
  S(aiBone); F(aiBone, mNumWeights); F(aiBone, mArmature); F(aiBone, mNode);
  F(aiBone, mWeights); F(aiBone, mOffsetMatrix);
  S(aiQuatKey); F(aiQuatKey, mValue); F(aiQuatKey, mInterpolation);
  S(aiVectorKey); F(aiVectorKey, mInterpolation);
  S(aiMesh); F(aiMesh, mBones); F(aiMesh, mMaterialIndex); F(aiMesh, mMethod);
  F(aiMesh, mAABB); F(aiMesh, mTextureCoordsNames);
  S(aiNodeAnim); F(aiNodeAnim, mRotationKeys); F(aiNodeAnim, mPostState);
  S(aiAnimation); F(aiAnimation, mChannels);
  S(aiScene); F(aiScene, mAnimations); F(aiScene, mMetaData); F(aiScene, mName);
  F(aiScene, mPrivate);
  S(aiNode); F(aiNode, mMetaData);
  return 0;
}
"""


def test_struct_layout_matches_the_librarys_headers(tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    lib = assimp()
    include = next(
        (
            d
            for d in (lib.path.parent.parent / "include", Path("/usr/include"))
            if (d / "assimp" / "scene.h").is_file()
        ),
        None,
    )
    if cc is None or include is None:
        pytest.skip("needs a C compiler and libassimp's headers")
    (tmp_path / "probe.c").write_text(C_PROBE)
    subprocess.run(
        [cc, "-I", str(include), "-o", str(tmp_path / "probe"), str(tmp_path / "probe.c")],
        check=True,
        capture_output=True,
        timeout=120,
    )
    out = subprocess.run([str(tmp_path / "probe")], capture_output=True, text=True, check=True)
    c = {k: int(v) for k, v in (line.split() for line in out.stdout.splitlines())}
    import pyassimp.structs as s

    names = {
        "aiBone": s.Bone,
        "aiQuatKey": s.QuatKey,
        "aiVectorKey": s.VectorKey,
        "aiMesh": s.Mesh,
        "aiNodeAnim": s.NodeAnim,
        "aiAnimation": s.Animation,
        "aiScene": s.Scene,
        "aiNode": s.Node,
    }
    # fields pyassimp leaves alone carry a leading underscore; pyassimp spells mMetadata
    aliases = {
        "aiMesh.mAABB": "_mAABB",
        "aiMesh.mTextureCoordsNames": "_mTextureCoordsNames",
        "aiScene.mName": "_mName",
        "aiScene.mMetaData": "mMetadata",
        "aiNode.mMetaData": "mMetadata",
    }
    for key, value in c.items():
        struct, _, field = key.partition(".")
        cls = names[struct]
        if not field:
            assert ctypes.sizeof(cls) == value, struct
        else:
            assert getattr(cls, aliases.get(key, field)).offset == value, key


def test_pyassimp_reads_the_files_weights_and_rotation_keys(animated):
    """pyassimp's own API, with the corrected layout, returns the file's data."""
    assimp()
    import pyassimp

    f = GltfFile(animated)
    prim = f.mesh("strip")
    weights = f.accessor(prim["attributes"]["WEIGHTS_0"])
    ibm = f.accessor(f.doc["skins"][0]["inverseBindMatrices"]).reshape(-1, 4, 4)
    with pyassimp.load(str(animated), processing=0) as scene:
        mesh = scene.meshes[0]
        bones = {b.name: b for b in mesh.bones}
        assert sorted(bones) == ["a", "b"]
        for col, name in enumerate(("a", "b")):
            got = np.zeros(len(weights))
            for w in bones[name].weights:
                got[w.vertexid] = w.weight
            np.testing.assert_allclose(got, weights[:, col], atol=1e-7)
            np.testing.assert_allclose(bones[name].offsetmatrix, ibm[col].T, atol=1e-7)
        channel = scene.animations[0].channels[0]
        keys = channel.rotationkeys
        assert len(keys) == len(ROT_T)
        tps = scene.animations[0].tickspersecond
        np.testing.assert_allclose([k.time / tps for k in keys], ROT_T, atol=1e-7)
        wxyz = np.array([k.value for k in keys])
        np.testing.assert_allclose(wxyz[:, [1, 2, 3, 0]], ROT_Q, atol=1e-7)


def test_the_shipped_layout_misreads_the_same_scene(animated):
    """The defect itself: pyassimp 5.2.5's declarations read another field as the
    weight array, and rotation keys at a 24-byte stride."""
    lib = assimp()
    shipped = original_structs()
    ptr = lib.import_file(str(animated), 0)
    try:
        scene = ptr.contents
        mesh = scene.mMeshes[0].contents
        raw_bone = ctypes.cast(mesh.mBones[1], ctypes.POINTER(shipped.Bone)).contents
        fixed_bone = mesh.mBones[1].contents
        assert (
            fixed_bone.mNumWeights > 0 and ctypes.cast(fixed_bone.mWeights, ctypes.c_void_p).value
        )
        # what pyassimp 5.2.5 takes for the weights is mArmature: NULL here
        assert ctypes.cast(raw_bone.mWeights, ctypes.c_void_p).value is None
        channel = scene.mAnimations[0].contents.mChannels[0].contents
        shipped_keys = ctypes.cast(channel.mRotationKeys, ctypes.POINTER(shipped.QuatKey))
        q1 = shipped_keys[1].mValue
        misread = np.array([q1.x, q1.y, q1.z, q1.w])
        assert not np.allclose(misread, ROT_Q[1], atol=1e-3)
        good = channel.mRotationKeys[1].mValue
        np.testing.assert_allclose([good.x, good.y, good.z, good.w], ROT_Q[1], atol=1e-7)
    finally:
        lib.release(ptr)


def test_layout_self_test_passes_on_this_library():
    check_layout(assimp())  # raises ModelError on a mismatch
