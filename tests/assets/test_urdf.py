"""URDF / xacro import: the rig's kinematics against yourdfpy's, meshes, materials,
package resolution and the errors bad descriptions get."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.kit import DESCRIPTIONS
from twin.assets import load_model
from twin.assets.packages import PackageResolver, parse_package_paths
from twin.assets.urdf import Z_UP_TO_Y_UP
from twin.cli.main import main
from twin.errors import ModelError

SIX_ARM = DESCRIPTIONS / "six_arm.urdf"
TINY_XACRO = DESCRIPTIONS / "tiny_arm_description" / "urdf" / "tiny_arm.urdf.xacro"


def _reference(path: Path, text: str | None = None):
    import io

    import yourdfpy

    from twin.assets.packages import PackageResolver
    from twin.assets.urdf import urdf_text

    text = text or urdf_text(path, PackageResolver(path))
    return yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=True, load_meshes=False)


@pytest.mark.parametrize("path", [SIX_ARM, TINY_XACRO], ids=["six_arm", "tiny_xacro"])
def test_forward_kinematics_equals_yourdfpy(path):
    model = load_model(path)
    sk = model.skeleton
    ref = _reference(path)
    rng = np.random.default_rng(7)
    actuated = ref.actuated_joint_names  # moving joints that mimic nothing
    assert set(actuated) == {
        n
        for i, n in enumerate(sk.joint_names)
        if sk.joint_types[i] != "fixed" and i not in sk.mimic
    }
    for _ in range(20):
        values = np.zeros(sk.joint_count)
        cfg = []
        for name in actuated:
            lo, hi = model.joint_limits.get(name, (-math.pi, math.pi))
            v = rng.uniform(lo, hi)
            values[sk.index(name)] = v
            cfg.append(v)
        ref.update_cfg(np.array(cfg))
        world = sk.world_matrices(sk.pose_from_values(values))
        for k, name in enumerate(sk.joint_names):
            link = model.joint_extras[name]["link"]
            expected = Z_UP_TO_Y_UP @ ref.get_transform(link, ref.base_link)
            np.testing.assert_allclose(world[k], expected, atol=1e-9, err_msg=name)


def test_six_arm_joints_metadata_and_mimic():
    model = load_model(SIX_ARM)
    sk = model.skeleton
    assert sk.joint_names == ["base_link", "joint1", "joint2", "joint3", "joint4", "gripper",
                              "gripper_sub", "tool"]  # fmt: skip
    assert sk.joint_types == ["fixed", "revolute", "revolute", "revolute", "revolute",
                              "prismatic", "prismatic", "fixed"]  # fmt: skip
    ex = model.joint_extras
    assert ex["joint1"]["urdf_type"] == "continuous" and "joint1" not in model.joint_limits
    assert model.joint_limits["joint2"] == (-1.5, 1.5)
    assert model.joint_limits["gripper"] == (-0.004, 0.015)
    assert ex["joint3"]["velocity_limit"] == 10.0
    assert ex["gripper"]["velocity_limit"] == 0.05
    assert ex["gripper_sub"]["mimic"] == {"joint": "gripper", "multiplier": 1.0, "offset": 0.001}
    assert ex["tool"]["link"] == "tool_link" and ex["tool"]["joint_type"] == "fixed"
    # the mimic finger: value = gripper × 1 + 1 mm, through pose_from_values and apply_mimic
    values = np.zeros(sk.joint_count)
    values[sk.index("gripper")] = 0.01
    pose = sk.pose_from_values(values)
    assert sk.joint_values(pose)[sk.index("gripper_sub")] == pytest.approx(0.011, abs=1e-12)
    values[sk.index("gripper")] = 0.007
    pose = sk.pose_from_values(values)
    k = sk.index("gripper_sub")
    pose.translations[k] = sk.rest_translations[k]  # the mimic finger back at rest
    sk.apply_mimic(pose)
    assert sk.joint_values(pose)[k] == pytest.approx(0.008, abs=1e-12)


def test_six_arm_primitives_materials_and_rigid_skin():
    model = load_model(SIX_ARM)
    names = [m.name for m in model.meshes]
    assert names == ["base_link:cylinder", "link1:box", "link2:box", "link3:box",
                     "link4:sphere", "finger_left:box", "finger_right:box"]  # fmt: skip
    colours = {model.materials[m.material].name for m in model.meshes}
    assert colours == {"dark", "orange", "light"}  # a named material reused by other links
    orange = next(m for m in model.materials if m.name == "orange")
    np.testing.assert_allclose(orange.base_color, [1.0, 0.45, 0.1, 1.0])
    sk = model.skeleton
    for m in model.meshes:
        link = m.name.split(":")[0]
        bone = next(
            k for k, n in enumerate(sk.joint_names) if model.joint_extras[n]["link"] == link
        )
        assert np.all(m.joints[:, 0] == bone) and np.all(m.weights[:, 0] == 1.0)
    # the base cylinder (r 50 mm, 40 mm tall, Z up in the URDF) stands on the floor, Y up
    base = model.meshes[0].positions
    np.testing.assert_allclose(base.min(axis=0), [-0.05, 0.0, -0.05], atol=1e-6)
    np.testing.assert_allclose(base.max(axis=0), [0.05, 0.04, 0.05], atol=1e-6)
    # the box of link2 (30 × 30 × 150 mm) spans y 0.12..0.27 at rest
    box = model.meshes[2].positions
    np.testing.assert_allclose(box[:, 1].min(), 0.12, atol=1e-6)
    np.testing.assert_allclose(box[:, 1].max(), 0.27, atol=1e-6)
    # normals are unit and point outwards (flat box faces stay flat)
    n = model.meshes[2].normals
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)
    assert len(np.unique(np.round(n, 6), axis=0)) == 6


def test_xacro_with_macro_include_and_package_meshes():
    model = load_model(TINY_XACRO)
    sk = model.skeleton
    assert sk.joint_names == ["base_link", "joint1", "joint2"]
    assert model.name == "tiny_arm"
    # ${} maths: -pi/2 .. radians(100); the velocity from a property 2π/3
    assert model.joint_limits["joint2"] == pytest.approx((-math.pi / 2, math.radians(100)))
    assert model.joint_extras["joint1"]["velocity_limit"] == pytest.approx(2 * math.pi / 3)
    np.testing.assert_allclose(sk.rest_translations[1], [0.0, 0.0, 0.02])  # 20 / 1000
    base, bar1, bar2 = model.meshes
    # STL in millimetres with scale 0.001: 60 × 60 × 20 mm
    np.testing.assert_allclose(base.positions.max(axis=0) - base.positions.min(axis=0),
                               [0.06, 0.02, 0.06], atol=1e-6)  # fmt: skip
    # COLLADA in millimetres, Z up, 100 mm along its Z: along the link's Z (ROS reads the
    # file's axes as they are), which is model +Y; it starts at the joint (y = 0.02)
    np.testing.assert_allclose(bar1.positions[:, 1].min(), 0.02, atol=1e-6)
    np.testing.assert_allclose(bar1.positions[:, 1].max(), 0.12, atol=1e-6)
    np.testing.assert_allclose(bar2.positions[:, 1].max(), 0.22, atol=1e-6)
    mats = {model.materials[m.material].name for m in model.meshes}
    assert mats == {"grey", "blue"}  # URDF material on the STL, the file's own on the DAE
    blue = next(m for m in model.materials if m.name == "blue")
    np.testing.assert_allclose(blue.base_color[:3], [0.1, 0.3, 0.8], atol=1e-6)


def test_model_show_lists_the_urdf_joint_tree(capsys):
    assert main(["model", "show", str(SIX_ARM)]) == 0
    out = capsys.readouterr().out
    assert "joints     8 (6 moving)" in out
    assert "gripper_sub" in out and "mimic gripper × 1" in out
    assert "-85.9°..85.9°" in out  # joint2: ±1.5 rad


# ------------------------------------------------------------------ package resolution


def _copy_packages(tmp_path: Path) -> Path:
    root = tmp_path / "ws" / "src"
    shutil.copytree(DESCRIPTIONS / "tiny_arm_description", root / "tiny_arm_description")
    shutil.copytree(DESCRIPTIONS / "tiny_arm_meshes", root / "tiny_arm_meshes")
    return root


def test_package_found_beside_an_ancestor_and_through_the_flag_and_env(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    root = _copy_packages(tmp_path)
    entry = root / "tiny_arm_description" / "urdf" / "tiny_arm.urdf.xacro"
    r = PackageResolver(entry)
    assert r.package("tiny_arm_meshes") == (root / "tiny_arm_meshes").resolve()  # a sibling
    # moved elsewhere: the meshes package is no longer beside it
    other = tmp_path / "elsewhere"
    shutil.move(str(root / "tiny_arm_meshes"), other / "tiny_arm_meshes")
    with pytest.raises(ModelError) as err:
        load_model(entry)
    msg = str(err.value)
    assert "package 'tiny_arm_meshes' not found" in msg and "--package-path" in msg
    assert str(entry) in msg
    # ROS_PACKAGE_PATH finds it
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(other))
    assert len(load_model(entry).meshes) == 3
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    # so does --package-path NAME=DIR
    paths = parse_package_paths([f"tiny_arm_meshes={other / 'tiny_arm_meshes'}"])
    assert len(load_model(entry, package_paths=paths).meshes) == 3


def test_package_path_flag_is_checked(tmp_path):
    with pytest.raises(ModelError, match="is not NAME=DIR"):
        parse_package_paths(["nodir"])
    with pytest.raises(ModelError, match="no such folder"):
        parse_package_paths([f"pkg={tmp_path / 'missing'}"])


def test_file_and_relative_uris(tmp_path):
    stl = DESCRIPTIONS / "tiny_arm_description" / "meshes" / "base.stl"
    r = PackageResolver(tmp_path / "robot.urdf")
    assert r.resolve(f"file://{stl}") == stl
    shutil.copy(stl, tmp_path / "b.stl")
    assert r.resolve("b.stl") == tmp_path / "b.stl"
    with pytest.raises(ModelError, match="only package://, file:// and plain paths"):
        r.resolve("http://example.org/b.stl")


# ------------------------------------------------------------------------- bad input

ROBOT = """<?xml version="1.0"?>
<robot name="bad">
{body}
</robot>
"""


def _write(tmp_path, body: str, name="bad.urdf") -> Path:
    path = tmp_path / name
    path.write_text(ROBOT.format(body=body))
    return path


def _joint(name, parent, child, kind="revolute"):
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )


def _error(path) -> str:
    with pytest.raises(ModelError) as err:
        load_model(path)
    msg = str(err.value)
    assert msg.startswith(str(path)), msg
    return msg


def test_joint_cycle_is_refused(tmp_path):
    body = ('<link name="a"/><link name="b"/><link name="c"/>'
            + _joint("ab", "a", "b") + _joint("bc", "b", "c") + _joint("ca", "c", "a"))  # fmt: skip
    msg = _error(_write(tmp_path, body))
    assert "cycle" in msg and 'joint "ab"' in msg


def test_cycle_beside_a_root_is_refused(tmp_path):
    body = ('<link name="root"/><link name="b"/><link name="c"/>'
            + _joint("bc", "b", "c") + _joint("cb", "c", "b"))  # fmt: skip
    msg = _error(_write(tmp_path, body))
    assert 'cycle (joint "cb" → joint "bc"), cut off from the root link' in msg


def test_two_roots_are_refused(tmp_path):
    body = '<link name="a"/><link name="b"/><link name="c"/>' + _joint("ab", "a", "b")
    msg = _error(_write(tmp_path, body))
    assert "2 root links (a, c)" in msg


def test_unknown_joint_type_is_refused(tmp_path):
    body = '<link name="a"/><link name="b"/>' + _joint("hinge", "a", "b", kind="hinged")
    msg = _error(_write(tmp_path, body))
    assert "<joint name=\"hinge\">: unknown joint type 'hinged'" in msg


def test_floating_joint_is_refused_clearly(tmp_path):
    body = '<link name="a"/><link name="b"/>' + _joint("free", "a", "b", kind="floating")
    assert "type 'floating' is not supported" in _error(_write(tmp_path, body))


def test_joint_naming_a_missing_link_is_refused(tmp_path):
    body = '<link name="a"/>' + _joint("j", "a", "ghost")
    assert '<joint name="j">: child link "ghost" is not a <link>' in _error(_write(tmp_path, body))


def test_missing_mesh_names_the_uri_and_where_it_looked(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "package.xml").write_text("<package><name>pkg</name></package>")
    body = ('<link name="a"><visual><geometry><mesh filename="package://pkg/meshes/gone.stl"/>'
            "</geometry></visual></link>")  # fmt: skip
    path = _write(tmp_path / "pkg", body)
    msg = _error(path)
    assert "'package://pkg/meshes/gone.stl'" in msg and '<link name="a"> <mesh>' in msg
    assert f"in package 'pkg' at {(tmp_path / 'pkg').resolve()}" in msg
    body = (
        '<link name="a"><visual><geometry><mesh filename="rel/gone.dae"/></geometry>'
        "</visual></link>"
    )
    msg = _error(_write(tmp_path, body, "rel.urdf"))
    assert "'rel/gone.dae': no such file" in msg and f"relative to {tmp_path}" in msg


def test_broken_xacro_expression_names_the_file(tmp_path):
    shutil.copytree(DESCRIPTIONS / "tiny_arm_description", tmp_path / "tiny_arm_description")
    shutil.copytree(DESCRIPTIONS / "tiny_arm_meshes", tmp_path / "tiny_arm_meshes")
    parts = tmp_path / "tiny_arm_description" / "urdf" / "parts.xacro"
    parts.write_text(
        parts.read_text().replace('velocity="${max_speed}"', 'velocity="${max_sped * 2}"')
    )
    entry = tmp_path / "tiny_arm_description" / "urdf" / "tiny_arm.urdf.xacro"
    with pytest.raises(ModelError) as err:
        load_model(entry)
    msg = str(err.value)
    assert "max_sped" in msg and "macro 'bar_link'" in msg
    assert str(entry) in msg
    # a broken expression in the entry file itself
    bad = tmp_path / "tiny_arm_description" / "urdf" / "bad.urdf.xacro"
    bad.write_text(entry.read_text().replace("${20 / 1000}", "${20 / }"))
    with pytest.raises(ModelError) as err:
        load_model(bad)
    assert str(err.value).startswith(f"{bad}: xacro")


def test_not_xml_is_a_clear_error(tmp_path):
    path = tmp_path / "x.urdf"
    path.write_text("<robot><link name='a'></robot>")
    assert "not valid XML" in _error(path)
