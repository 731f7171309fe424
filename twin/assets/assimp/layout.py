"""The one place where pyassimp 5.2.5's ctypes declarations are corrected.

pyassimp 5.2.5 (the PyPI release) declares two libassimp structs with an older
layout than every libassimp since 5.1 (Debian's 5.2, cmeel-assimp's 6.0):

* ``aiBone`` lacks ``mArmature`` and ``mNode`` (two ``aiNode*``) between
  ``mNumWeights`` and ``mWeights``, so pyassimp reads ``mArmature`` as the weight
  array (NULL or garbage) and an offset matrix 16 bytes too early;
* ``aiQuatKey`` lacks ``mInterpolation`` after ``mValue``: its stride is 32 bytes,
  not 24, so every rotation key after the first is read from the wrong place
  (``aiVectorKey`` lacks the same field but pads to the right 24-byte stride).

Upstream fixed both in assimp pull request 6001 (not in a pyassimp release yet).
ctypes ``_fields_`` cannot be changed once set, so :func:`apply` builds corrected
classes for these structs and for every struct that embeds them by pointer
(``aiMesh`` → ``aiBone``, ``aiNodeAnim`` → ``aiQuatKey``, ``aiAnimation`` →
``aiNodeAnim``, ``aiScene`` → ``aiMesh``/``aiAnimation``), puts them into
``pyassimp.structs`` (which ``pyassimp.core`` looks its classes up in at call time)
and re-types the library functions that return an ``aiScene*``. The trailing
fields pyassimp also lacks (``aiMesh.mAABB``/``mTextureCoordsNames``,
``aiScene.mName``/``mSkeletons``) are declared too, with a leading underscore so
that pyassimp's generic converter leaves them alone.

Only the layout changes; names and meaning stay pyassimp's, so ``pyassimp.load``
and ``pyassimp.export`` work as documented afterwards. ``tests/assets/assimp/test_assimp.py``
proves that weights, offset matrices and rotation keys read back equal the file's."""

from __future__ import annotations

from ctypes import POINTER, Structure, c_char, c_double, c_int, c_uint, c_void_p

#: sizeof() of the corrected structs on 64-bit platforms, as compiled from the
#: libassimp 6.0 headers (the test suite checks the classes against these).
EXPECTED_SIZES = {"Bone": 1120, "QuatKey": 32, "VectorKey": 24, "Mesh": 1320, "Scene": 1168}

_applied: dict[str, type] = {}


def apply(structs, assimp_lib=None) -> dict[str, type]:
    """Patch the module ``pyassimp.structs`` in place (idempotent).

    assimp_lib: pyassimp.core's ``AssimpLib``; its functions that return an
    ``aiScene*`` are re-typed to the corrected Scene. Returns the new classes."""
    if getattr(structs, "_twin_fixed", False):
        _retype(structs, assimp_lib)
        return _applied

    Node, String, Matrix4x4 = structs.Node, structs.String, structs.Matrix4x4
    Vector3D, Quaternion = structs.Vector3D, structs.Quaternion

    class Bone(Structure):
        """aiBone (mesh.h) with mArmature and mNode."""

        _fields_ = [
            ("mName", String),
            ("mNumWeights", c_uint),
            ("mArmature", POINTER(Node)),
            ("mNode", POINTER(Node)),
            ("mWeights", POINTER(structs.VertexWeight)),
            ("mOffsetMatrix", Matrix4x4),
        ]

    class VectorKey(Structure):
        """aiVectorKey (anim.h) with mInterpolation."""

        _fields_ = [("mTime", c_double), ("mValue", Vector3D), ("mInterpolation", c_int)]

    class QuatKey(Structure):
        """aiQuatKey (anim.h) with mInterpolation (stride 32 bytes)."""

        _fields_ = [("mTime", c_double), ("mValue", Quaternion), ("mInterpolation", c_int)]

    class NodeAnim(Structure):
        _fields_ = [
            ("mNodeName", String),
            ("mNumPositionKeys", c_uint),
            ("mPositionKeys", POINTER(VectorKey)),
            ("mNumRotationKeys", c_uint),
            ("mRotationKeys", POINTER(QuatKey)),
            ("mNumScalingKeys", c_uint),
            ("mScalingKeys", POINTER(VectorKey)),
            ("mPreState", c_uint),
            ("mPostState", c_uint),
        ]

    class Animation(Structure):
        _fields_ = [
            ("mName", String),
            ("mDuration", c_double),
            ("mTicksPerSecond", c_double),
            ("mNumChannels", c_uint),
            ("mChannels", POINTER(POINTER(NodeAnim))),
            ("mNumMeshChannels", c_uint),
            ("mMeshChannels", POINTER(POINTER(structs.MeshAnim))),
            ("mNumMorphMeshChannels", c_uint),
            ("mMorphMeshChannels", POINTER(POINTER(structs.MeshMorphAnim))),
        ]

    old_mesh = dict(structs.Mesh._fields_)

    class AABB(Structure):
        _fields_ = [("mMin", Vector3D), ("mMax", Vector3D)]

    class Mesh(Structure):
        AI_MAX_NUMBER_OF_COLOR_SETS = structs.Mesh.AI_MAX_NUMBER_OF_COLOR_SETS
        AI_MAX_NUMBER_OF_TEXTURECOORDS = structs.Mesh.AI_MAX_NUMBER_OF_TEXTURECOORDS
        _fields_ = [
            ("mPrimitiveTypes", c_uint),
            ("mNumVertices", c_uint),
            ("mNumFaces", c_uint),
            ("mVertices", POINTER(Vector3D)),
            ("mNormals", POINTER(Vector3D)),
            ("mTangents", POINTER(Vector3D)),
            ("mBitangents", POINTER(Vector3D)),
            ("mColors", old_mesh["mColors"]),
            ("mTextureCoords", old_mesh["mTextureCoords"]),
            ("mNumUVComponents", old_mesh["mNumUVComponents"]),
            ("mFaces", POINTER(structs.Face)),
            ("mNumBones", c_uint),
            ("mBones", POINTER(POINTER(Bone))),
            ("mMaterialIndex", c_uint),
            ("mName", String),
            ("mNumAnimMeshes", c_uint),
            ("mAnimMeshes", POINTER(POINTER(structs.AnimMesh))),
            ("mMethod", c_uint),
            ("_mAABB", AABB),
            ("_mTextureCoordsNames", POINTER(POINTER(String))),
        ]

    class Scene(Structure):
        AI_SCENE_FLAGS_INCOMPLETE = structs.Scene.AI_SCENE_FLAGS_INCOMPLETE
        AI_SCENE_FLAGS_VALIDATED = structs.Scene.AI_SCENE_FLAGS_VALIDATED
        AI_SCENE_FLAGS_VALIDATION_WARNING = structs.Scene.AI_SCENE_FLAGS_VALIDATION_WARNING
        AI_SCENE_FLAGS_NON_VERBOSE_FORMAT = structs.Scene.AI_SCENE_FLAGS_NON_VERBOSE_FORMAT
        AI_SCENE_FLAGS_TERRAIN = structs.Scene.AI_SCENE_FLAGS_TERRAIN
        AI_SCENE_FLAGS_ALLOW_SHARED = structs.Scene.AI_SCENE_FLAGS_ALLOW_SHARED
        _fields_ = [
            ("mFlags", c_uint),
            ("mRootNode", POINTER(Node)),
            ("mNumMeshes", c_uint),
            ("mMeshes", POINTER(POINTER(Mesh))),
            ("mNumMaterials", c_uint),
            ("mMaterials", POINTER(POINTER(structs.Material))),
            ("mNumAnimations", c_uint),
            ("mAnimations", POINTER(POINTER(Animation))),
            ("mNumTextures", c_uint),
            ("mTextures", POINTER(POINTER(structs.Texture))),
            ("mNumLights", c_uint),
            ("mLights", POINTER(POINTER(structs.Light))),
            ("mNumCameras", c_uint),
            ("mCameras", POINTER(POINTER(structs.Camera))),
            ("mMetadata", POINTER(structs.Metadata)),
            ("_mName", String),
            ("_mNumSkeletons", c_uint),
            ("_mSkeletons", c_void_p),
            ("mPrivate", POINTER(c_char)),
        ]

    fixed = {
        "Bone": Bone,
        "VectorKey": VectorKey,
        "QuatKey": QuatKey,
        "NodeAnim": NodeAnim,
        "Animation": Animation,
        "Mesh": Mesh,
        "Scene": Scene,
    }
    for name, cls in fixed.items():
        cls.__name__ = cls.__qualname__ = name
        cls.__module__ = structs.__name__
        cls.__doc__ = (cls.__doc__ or f"{name} (libassimp ≥ 5.1 layout)") + " [twin fix]"
        setattr(structs, name, cls)
    structs._twin_fixed = True
    _applied.update(fixed)
    _retype(structs, assimp_lib)
    return _applied


def _retype(structs, assimp_lib) -> None:
    if assimp_lib is None:
        return
    for fn in (assimp_lib.load, assimp_lib.load_mem):
        fn.restype = POINTER(structs.Scene)


def check_sizes() -> dict[str, tuple[int, int]]:
    """{name: (sizeof, expected)} for every corrected struct whose size differs."""
    from ctypes import sizeof

    return {
        name: (sizeof(cls), EXPECTED_SIZES[name])
        for name, cls in _applied.items()
        if name in EXPECTED_SIZES and sizeof(cls) != EXPECTED_SIZES[name]
    }


__all__ = ["EXPECTED_SIZES", "apply", "check_sizes"]
