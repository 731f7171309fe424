"""A layout self-test run once when libassimp is loaded.

A struct layout that does not match the library (a libassimp built without
ASSIMP_BUILD_NO_ARMATUREPOPULATE_PROCESS's fields, a future layout change) would
make every bone weight and rotation key silently wrong. So a tiny skinned,
animated glTF, written in memory, is imported and its weights, bind matrix and
rotation keys must read back as written; otherwise a ModelError explains."""

from __future__ import annotations

import ctypes

import numpy as np

from twin.assets.gltf import GltfBuilder
from twin.errors import ModelError

WEIGHTS = np.array([0.25, 0.5, 0.75])
ROTATION_KEYS = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.6, 0.0, 0.8], [0.0, 0.0, 0.6, 0.8]])
KEY_TIMES = np.array([0.0, 0.5, 2.0])


def probe_gltf() -> bytes:
    """A 3-vertex, 2-joint model with a 3-key rotation animation (embedded buffer)."""
    b = GltfBuilder("twin layout self-test")
    mesh = b.mesh(
        "probe",
        positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]],
        indices=[[0, 1, 2]],
        joints=[[0, 1, 0, 0]] * 3,
        weights=np.stack([1 - WEIGHTS, WEIGHTS, 0 * WEIGHTS, 0 * WEIGHTS], axis=1),
    )
    child = b.node("b", translation=[0.0, 2.0, 0.0])
    root = b.node("a", children=[child], root=True)
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 1, 3] = -2.0
    skin = b.skin([root, child], ibm)
    b.node("probe", mesh=mesh, skin=skin, root=True)
    b.animation("probe", [(child, "rotation", KEY_TIMES, ROTATION_KEYS, "LINEAR")])
    return b.embedded()


def check_layout(lib) -> None:
    ptr = lib.import_memory(probe_gltf(), 0, "gltf")
    if not ptr:
        raise ModelError(
            f"{lib.path}: libassimp cannot import its layout self-test model ({lib.last_error()})"
        )
    problems = []
    try:
        scene = ptr.contents
        mesh = scene.mMeshes[0].contents
        bones = {}
        for i in range(mesh.mNumBones):
            bone = mesh.mBones[i].contents
            if not ctypes.cast(bone.mWeights, ctypes.c_void_p).value:
                problems.append(f"bone {i} has no weight array")
                continue
            w = {
                bone.mWeights[k].mVertexId: bone.mWeights[k].mWeight
                for k in range(bone.mNumWeights)
            }
            bones[bone.mName.data.decode()] = (w, bone.mOffsetMatrix.b4)
        got = bones.get("b")
        if got is None or not np.allclose([got[0].get(k, 0.0) for k in range(3)], WEIGHTS):
            problems.append(f"weights of bone 'b' read as {got and got[0]}")
        elif abs(got[1] + 2.0) > 1e-6:
            problems.append(f"bind matrix of bone 'b' reads translation {got[1]}")
        if scene.mNumAnimations != 1:
            problems.append("the animation is missing")
        else:
            ch = scene.mAnimations[0].contents.mChannels[0].contents
            tps = scene.mAnimations[0].contents.mTicksPerSecond or 1.0
            keys = [ch.mRotationKeys[k] for k in range(ch.mNumRotationKeys)]
            q = np.array([[k.mValue.x, k.mValue.y, k.mValue.z, k.mValue.w] for k in keys])
            t = np.array([k.mTime for k in keys]) / tps
            if q.shape != ROTATION_KEYS.shape or not np.allclose(q, ROTATION_KEYS, atol=1e-6):
                problems.append(f"rotation keys read as {q.round(3).tolist()}")
            elif not np.allclose(t, KEY_TIMES, atol=1e-6):
                problems.append(f"key times read as {t.tolist()}")
    finally:
        lib.release(ptr)
    if problems:
        raise ModelError(
            f"{lib.path} (libassimp {'.'.join(map(str, lib.version))}) does not match the "
            f"struct layout twin reads ({'; '.join(problems)}); use the cmeel-assimp wheel "
            "(`pip install cmeel-assimp`)"
        )
