"""`twin model show`: the scene graph of the bundled arm and of a branched test model."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np

from tests.assets.kit import ibm_translate, strip
from twin.assets import ARM_JOINTS, load_model
from twin.assets.gltf import GltfBuilder
from twin.cli.main import main

TREE_CHARS = "│├└─ "


def show(capsys, *argv) -> list[str]:
    assert main(["model", "show", *argv]) == 0
    return capsys.readouterr().out.splitlines()


def section(lines: list[str], title: str) -> list[str]:
    """The indented lines after the line starting with title, up to a blank line."""
    start = next(i for i, line in enumerate(lines) if line.startswith(title))
    out = []
    for line in lines[start + 1 :]:
        if not line.strip():
            break
        out.append(line)
    return out


def tree(lines: list[str]) -> list[tuple[int, str, str]]:
    """(depth, entity name, rest of the line) for each row of the scene graph."""
    rows = []
    for line in section(lines, "scene graph")[1:]:  # [0] is the column header
        body = line[2:]
        name_at = len(body) - len(body.lstrip(TREE_CHARS))
        name, _, rest = body[name_at:].partition(" ")
        rows.append((name_at // 3, name, rest.strip()))
    return rows


def test_bundled_arm_tree_names_every_joint_in_order(capsys, arm):
    lines = show(capsys)
    rows = tree(lines)
    sk = arm.skeleton
    names = [name for _, name, _ in rows]
    # the model root, then the joints depth first (parents first), then the meshes
    assert names[0] == arm.name
    assert names[1 : 1 + sk.joint_count] == list(ARM_JOINTS) == sk.joint_names
    assert names[1 + sk.joint_count :] == [m.name for m in arm.meshes]
    # tree depth = joint depth + 1 (under the model root); meshes hang off the root
    depth = {-1: 0}
    for j, p in enumerate(sk.parents):
        depth[j] = depth[int(p)] + 1
        assert rows[1 + j][0] == depth[j], rows[1 + j]
    assert all(d == 1 for d, _, _ in rows[1 + sk.joint_count :])


def test_bundled_arm_joint_details(capsys, arm):
    rows = {name: rest for _, name, rest in tree(show(capsys))}
    assert rows["base"].startswith("fixed")
    assert re.match(r"revolute\s+\+Y\s+-180\.0°\.\.180\.0°", rows["base_yaw"])
    lo, hi = np.degrees(arm.joint_limits["shoulder"])
    assert re.match(rf"revolute\s+-Z\s+{lo:.1f}°\.\.{hi:.1f}°", rows["shoulder"])
    assert re.match(r"prismatic\s+-Z\s+-11\.0\.\.20\.0 mm", rows["gripper"])
    assert "mimic gripper × -1" in rows["gripper_mirror"]
    assert "mimic" not in rows["gripper"]
    # rest offset from the parent in mm: elbow sits 24 mm forward, 128 mm up of shoulder
    assert "(24.0, 128.0, 0.0)" in rows["elbow"]
    for mesh in arm.meshes:
        assert f"{mesh.vertex_count} vertices, {mesh.triangle_count} triangles" in rows[mesh.name]


def test_bundled_arm_meshes_materials_clips(capsys, arm):
    lines = show(capsys)
    skinning = {line.split()[0]: line for line in section(lines, "skinning")}
    cable = arm.meshes[[m.name for m in arm.meshes].index("cable_rubber")]
    blended = int(np.count_nonzero((cable.weights > 0).sum(axis=1) > 1))
    assert blended > 0
    assert f"≤2 weights  {blended}/{cable.vertex_count} blended" in skinning["cable_rubber"]
    assert "≤1 weights  0/" in skinning["servo_plastic"]
    materials = section(lines, "materials")
    assert len(materials) == len(arm.materials)
    assert any("texture brushed_aluminium.png" in line for line in materials)
    clips = section(lines, "clips")
    assert len(clips) == len(arm.clips) == 1
    demo = arm.clips["demo"]
    assert clips[0].split()[0] == "demo" and f"{demo.duration:.3f} s" in clips[0]
    assert f"{len(demo.keyframe_times())} keyframes" in clips[0]
    components = {line.split()[0]: line for line in section(lines, "components")}
    assert "Rig" in components["model"] and "GlobalTransform" in components["joint"]
    assert "MeshRef" in components["mesh"]


def branched_model(path):
    """hip (root) → left (revolute about +X, limits) → left_tip (fixed);
    hip → right (revolute, mimic of left × 0.5). One skinned strip, no animation."""
    b = GltfBuilder("twin tests")
    pos, tris = strip()
    t = np.clip(pos[:, 1] - 0.5, 0.0, 1.0)
    mesh = b.mesh(
        "strip",
        positions=pos,
        indices=tris,
        normals=np.tile([0.0, 0.0, 1.0], (len(pos), 1)),
        joints=np.tile([0, 1, 0, 0], (len(pos), 1)),
        weights=np.stack([1 - t, t, 0 * t, 0 * t], axis=1),
        material=b.material("paint", [0.8, 0.2, 0.1, 1.0], roughness=0.5),
    )
    tip = b.node("left_tip", translation=[0.0, 0.5, 0.0], extras={"joint_type": "fixed"})
    left = b.node(
        "left",
        translation=[-0.1, 1.0, 0.0],
        children=[tip],
        extras={"joint_type": "revolute", "axis": [1, 0, 0], "limits": [-0.5, 1.0]},
    )
    right = b.node(
        "right",
        translation=[0.1, 1.0, 0.0],
        extras={
            "joint_type": "revolute",
            "axis": [0.6, 0.8, 0.0],
            "mimic": {"joint": "left", "multiplier": 0.5},
        },
    )
    hip = b.node("hip", children=[left, right], root=True)
    skin = b.skin([hip, left, tip, right], ibm_translate([[0, 0, 0], [-0.1, 1, 0], [-0.1, 1.5, 0],
                                                         [0.1, 1, 0]]))  # fmt: skip
    b.node("strip_mesh", mesh=mesh, skin=skin, root=True)
    b.write(path)
    return path


def test_branched_model_tree(capsys, tmp_path):
    path = branched_model(tmp_path / "branched.gltf")
    model = load_model(path)
    lines = show(capsys, str(path))
    assert lines[0].startswith(f"model      {model.name}") and str(path.name) in lines[0]
    graph = section(lines, "scene graph")
    names = [n for _, n, _ in tree(lines)]
    assert names == [model.name, "hip", "left", "left_tip", "right", "strip"]
    assert names[1:5] == model.skeleton.joint_names
    # branches: left (not last) ├─, its child under a │ rail, right (last) └─
    body = [line[2:] for line in graph[1:]]
    assert body[2].startswith("│  ├─ left ")
    assert body[3].startswith("│  │  └─ left_tip ")
    assert body[4].startswith("│  └─ right ")
    assert body[5].startswith("└─ strip ")
    rows = {n: rest for _, n, rest in tree(lines)}
    assert re.match(r"revolute\s+\+X\s+-28\.6°\.\.57\.3°", rows["left"])
    assert "(0.600, 0.800, 0.000)" in rows["right"] and "no limits" in rows["right"]
    assert rows["right"].endswith("mimic left × 0.5")
    assert rows["hip"].startswith("fixed") and rows["left_tip"].startswith("fixed")
    assert "clips      0 (none embedded)" in lines


def test_missing_file_is_a_clear_error(tmp_path):
    missing = tmp_path / "nope.gltf"
    r = subprocess.run(
        [sys.executable, "-m", "twin", "model", "show", str(missing)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert str(missing) in r.stderr and "no such model file" in r.stderr


def test_help_lists_model_show(capsys):
    try:
        main(["model", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "show" in capsys.readouterr().out
