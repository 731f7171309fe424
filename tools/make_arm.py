"""Generate the bundled rigged ROBOTIS OpenMANIPULATOR-X model (glTF 2.0).

    python tools/make_arm.py            # rewrite models/openmanipulator_x.{gltf,bin}
                                        # and models/textures/brushed_aluminium.png
    python tools/make_arm.py --out DIR  # write somewhere else
    python tools/make_arm.py --check    # exit 1 if models/ differs from a fresh build

Running it again writes byte-identical files (tests/assets/test_arm.py checks).

Kinematics: ROBOTIS's ROS 2 description, the one source of this model and of
config/openmanipulator_x.toml (open_manipulator_description/urdf/open_manipulator_x/
open_manipulator_x.urdf of github.com/ROBOTIS-GIT/open_manipulator; see
models/README.md). Z-up there; here glTF's Y-up with the arm facing +X, metres:

    base → joint1 (base_yaw): 0.012 forward
    joint1 → joint2 (shoulder): 0.0595 up
    joint2 → joint3 (elbow): 0.024 forward, 0.128 up     (≈ 0.130)
    joint3 → joint4 (wrist): 0.124 forward
    joint4 → fingers: 0.0817 forward, ±0.021 sideways;   joint4 → tool: 0.126

The URDF's link1 frame (the model's origin) is joint1's plane: the base plate
and the yaw servo are drawn below it (BASE_DROP), so the servo stack keeps its
size. The rest pose is every servo at 0 rad: upper arm nearly vertical, forearm
and wrist horizontal. Revolute pitch axes are (0, 0, −1) here, which is the
URDF's +Y, so a positive angle is the same motion as on the real arm. Each joint
node carries extras: joint_type, axis (in the joint's frame), limits and
velocity_limit (the URDF's), mimic (gripper_mirror = gripper × −1: the URDF's
right finger slides along −Y with multiplier 1, the same motion), and urdf_joint
(the URDF joint's name).

Look: XM430-W350 housings (28.5 × 46.5 × 34 mm, dark, rounded edges) with
aluminium horns at every joint, link plates with round hubs, a textured
aluminium base plate, two fingers with rubber pads. A cable runs from the base
up the back of the arm to the gripper servo; its skin weights blend smoothly
across every joint it crosses (base_yaw, shoulder, elbow, wrist), so it bends
with the arm while the rigid parts stay rigid (weight 1 to their link)."""

from __future__ import annotations

import argparse
import filecmp
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from arm_geometry import (
    Part,
    catmull_rom,
    disc,
    dot,
    frame,
    merge,
    rounded_box,
    tube,
    unit,
)
from arm_texture import brushed_aluminium, png_bytes

from twin.assets.gltf import GltfBuilder

ROOT = Path(__file__).resolve().parents[1]
MODEL_NAME = "openmanipulator_x"
TEXTURE = "textures/brushed_aluminium.png"

# joints: name, parent, local translation (m), extras
PI = math.pi
URDF_VELOCITY = 4.8  # <limit velocity> of every joint in the URDF (rad/s, m/s)
JOINTS = [
    ("base", None, (0.0, 0.0, 0.0), {"joint_type": "fixed"}),
    (
        "base_yaw",
        "base",
        (0.012, 0.0, 0.0),
        {
            "joint_type": "revolute",
            "axis": [0.0, 1.0, 0.0],
            "limits": [-PI, PI],
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "joint1",
        },
    ),
    (
        "shoulder",
        "base_yaw",
        (0.0, 0.0595, 0.0),
        {
            "joint_type": "revolute",
            "axis": [0.0, 0.0, -1.0],
            "limits": [-1.5, 1.5],
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "joint2",
        },
    ),
    (
        "elbow",
        "shoulder",
        (0.024, 0.128, 0.0),
        {
            "joint_type": "revolute",
            "axis": [0.0, 0.0, -1.0],
            "limits": [-1.5, 1.4],
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "joint3",
        },
    ),
    (
        "wrist",
        "elbow",
        (0.124, 0.0, 0.0),
        {
            "joint_type": "revolute",
            "axis": [0.0, 0.0, -1.0],
            "limits": [-1.7, 1.97],
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "joint4",
            "tool_offset": [0.126, 0.0, 0.0],
        },
    ),
    (
        "gripper",
        "wrist",
        (0.0817, 0.0, -0.021),
        {
            "joint_type": "prismatic",
            "axis": [0.0, 0.0, -1.0],
            "limits": [-0.011, 0.02],
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "gripper_left_joint",
        },
    ),
    (
        "gripper_mirror",
        "wrist",
        (0.0817, 0.0, 0.021),
        {
            "joint_type": "prismatic",
            "axis": [0.0, 0.0, -1.0],
            "limits": [-0.02, 0.011],
            "mimic": {"joint": "gripper", "multiplier": -1.0},
            "velocity_limit": URDF_VELOCITY,
            "urdf_joint": "gripper_right_joint",
        },
    ),
]
NAMES = [j[0] for j in JOINTS]
BASE, YAW, SHOULDER, ELBOW, WRIST, FINGER_L, FINGER_R = range(7)


def joint_world() -> np.ndarray:
    world = np.zeros((len(JOINTS), 3))
    for i, (_, parent, t, _) in enumerate(JOINTS):
        world[i] = np.asarray(t) + (world[NAMES.index(parent)] if parent else 0.0)
    return world


J = joint_world()
X, Y, Z = np.eye(3)
#: How far below joint1's plane the base plate lies: the URDF puts joint2 0.0595
#: above joint1, the servo stack (plate 5 mm + XM430 34 mm + turntable) needs 77 mm.
BASE_DROP = 0.077 - 0.0595

# XM430-W350: 28.5 (W) × 46.5 (H) × 34 (D) mm; the horn axis runs along D, and
# sits 10 mm from the middle of H towards one end.
SERVO_W, SERVO_H, SERVO_D = 0.0285, 0.0465, 0.034
HORN_OFFSET = 0.010


def servo(horn_centre, horn_axis, long_dir, body_bone: int, horn_bone: int, idler=True):
    """Housing (dark) and horn/idler discs (aluminium). horn_centre: where the horn
    axis crosses the housing's mid-plane; long_dir: from the horn into the body."""
    horn_axis = np.asarray(horn_axis, float)
    long_dir = np.asarray(long_dir, float)
    w_dir = np.cross(long_dir, horn_axis)
    rot = frame(w_dir, long_dir)
    c = np.asarray(horn_centre, float)
    housing = (
        rounded_box((SERVO_W, SERVO_H, SERVO_D), 0.0032)
        .transformed(rot, c + long_dir * HORN_OFFSET)
        .rigid(body_bone)
    )
    disc_rot = frame(long_dir, horn_axis)  # disc axis (+Y) onto the horn axis
    horns = [
        disc(0.0105, 0.003, 0.0008)
        .transformed(disc_rot, c + horn_axis * (SERVO_D / 2 + 0.0015))
        .rigid(horn_bone)
    ]
    if idler:
        horns.append(
            disc(0.008, 0.002, 0.0006)
            .transformed(disc_rot, c - horn_axis * (SERVO_D / 2 + 0.001))
            .rigid(horn_bone)
        )
    return [housing], horns


def link_plate(hub, end, z: float, bone: int, hub_r=0.013, end_r=0.009, thick=0.004):
    """A side plate in the pitch plane: a round hub at hub (a horn axis), a bar of
    width 2·end_r, and a round end at end."""
    hub = np.asarray(hub, float) + Z * z
    end = np.asarray(end, float) + Z * z
    d = end - hub
    length = math.sqrt(dot(d, d))
    rot = frame(d, np.cross(Z, d))
    disc_rot = frame(d, Z)
    parts = [
        rounded_box((length, 2 * end_r, thick), thick * 0.45).transformed(rot, (hub + end) / 2),
        disc(hub_r, thick, 0.0009, 28).transformed(disc_rot, hub),
        disc(end_r, thick, 0.0009, 20).transformed(disc_rot, end),
    ]
    return [p.rigid(bone) for p in parts]


def build_parts() -> dict[str, list[Part]]:
    dark, white, metal, rubber = [], [], [], []

    def add(pair):
        dark.extend(pair[0])
        metal.extend(pair[1])

    # base: plate with four bolts, yaw servo standing on it (horn up)
    metal.append(
        rounded_box((0.11, 0.005, 0.09), 0.0022)
        .transformed(np.eye(3), (0.0, 0.0025 - BASE_DROP, 0.0))
        .rigid(BASE)
    )
    for sx in (-1, 1):
        for sz in (-1, 1):
            metal.append(
                disc(0.0035, 0.002, 0.0006, 16)
                .transformed(np.eye(3), (0.045 * sx, 0.006 - BASE_DROP, 0.035 * sz))
                .rigid(BASE)
            )
    add(servo((J[YAW][0], 0.005 + SERVO_D / 2 - BASE_DROP, 0.0), Y, -X, BASE, YAW, idler=False))
    # turntable (link2's seat) and the shoulder servo, horn sideways
    white.append(
        disc(0.018, 0.0017, 0.0005, 32)
        .transformed(np.eye(3), (J[YAW][0], 0.04288 - BASE_DROP, 0.0))
        .rigid(YAW)
    )
    add(servo(J[SHOULDER], Z, -Y, YAW, SHOULDER))
    # upper arm: plates from the shoulder horn up to the elbow servo's body
    d1 = unit(J[ELBOW] - J[SHOULDER])
    plate_z = SERVO_D / 2 + 0.0015 + 0.002
    for z in (plate_z, -plate_z):
        white.extend(link_plate(J[SHOULDER], J[ELBOW] - 0.023 * d1, z, SHOULDER))
    add(servo(J[ELBOW], Z, -d1, SHOULDER, ELBOW))
    # forearm: plates from the elbow horn to the wrist servo's body
    for z in (plate_z, -plate_z):
        white.extend(link_plate(J[ELBOW], J[WRIST] - 0.023 * X, z, ELBOW))
    add(servo(J[WRIST], Z, -X, ELBOW, WRIST))
    # wrist / gripper body: short plates, the gripper servo lying flat, palm, rail
    for z in (plate_z, -plate_z):
        white.extend(link_plate(J[WRIST], J[WRIST] + 0.050 * X, z, WRIST, hub_r=0.012))
    add(servo(J[WRIST] + 0.032 * X, Y, X, WRIST, WRIST))
    white.append(
        rounded_box((0.016, 0.024, 0.060), 0.003)
        .transformed(np.eye(3), J[WRIST] + 0.070 * X)
        .rigid(WRIST)
    )
    metal.append(
        rounded_box((0.006, 0.008, 0.066), 0.0015)
        .transformed(np.eye(3), J[WRIST] + 0.081 * X)
        .rigid(WRIST)
    )
    # fingers slide along the rail (z); rubber pads on their inner faces
    for bone, side in ((FINGER_L, 1.0), (FINGER_R, -1.0)):
        base = J[bone]
        white.append(
            rounded_box((0.048, 0.020, 0.007), 0.0025)
            .transformed(np.eye(3), base + 0.020 * X)
            .rigid(bone)
        )
        rubber.append(
            rounded_box((0.030, 0.016, 0.002), 0.0008)
            .transformed(np.eye(3), base + 0.028 * X + Z * side * 0.0042)
            .rigid(bone)
        )
    rubber.append(cable())
    return {"servo_plastic": dark, "link_white": white, "aluminium": metal, "cable_rubber": rubber}


def cable() -> Part:
    """The flexible cable: a tube along control points, each with a bone coordinate
    u (bone index, fractional inside a blend). Between two integers the weight moves
    from bone ⌊u⌋ to bone ⌊u⌋+1 along a smoothstep."""
    d1 = unit(J[ELBOW] - J[SHOULDER])
    n1 = np.array([-d1[1], d1[0], 0.0])  # behind the upper arm
    elbow_out = unit(n1 + Y)
    ctrl = [
        ((-0.034, 0.002 - BASE_DROP, 0.0), 0.0),
        ((-0.032, 0.026 - BASE_DROP, 0.0), 0.0),
        ((-0.025, 0.042 - BASE_DROP, 0.0), 0.5),
        ((-0.016, 0.056 - BASE_DROP, 0.0), 1.0),
        ((-0.012, 0.070 - BASE_DROP, 0.0), 1.0),
        (J[SHOULDER] + 0.024 * n1, 1.5),
        (J[SHOULDER] + 0.024 * n1 + 0.035 * d1, 2.0),
        (J[ELBOW] + 0.024 * n1 - 0.045 * d1, 2.0),
        (J[ELBOW] + 0.026 * elbow_out, 2.5),
        (J[ELBOW] + (0.030, 0.024, 0.0), 3.0),
        (J[WRIST] + (-0.040, 0.024, 0.0), 3.0),
        (J[WRIST] + (0.0, 0.026, 0.0), 3.5),
        (J[WRIST] + (0.024, 0.0215, 0.0), 4.0),
        (J[WRIST] + (0.026, 0.012, 0.0), 4.0),
    ]
    points = np.array([p for p, _ in ctrl], float)
    u_ctrl = np.array([u for _, u in ctrl])
    path, param = catmull_rom(points, 12)
    u = np.interp(param, np.arange(len(ctrl)), u_ctrl)
    part = tube(path, 0.003, 12)
    rings = np.repeat(u, 13)
    lo = np.floor(rings).astype(np.int64)
    t = rings - lo
    s = t * t * (3.0 - 2.0 * t)
    chain = np.array([BASE, YAW, SHOULDER, ELBOW, WRIST, WRIST])
    part.bones = np.stack([chain[lo], chain[np.minimum(lo + 1, 5)]], axis=1)
    part.blend = s
    return part


def quat_axis_angle(axis, angle: float) -> list[float]:
    s = math.sin(angle / 2.0)
    return [axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2.0)]


DEMO_TIMES = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
DEMO = {
    "base_yaw": [0.0, 0.8, 0.8, -0.8, -0.8, 0.0, 0.0],
    "shoulder": [0.0, -0.5, 0.4, 0.4, -0.3, 0.2, 0.0],
    "elbow": [0.0, 0.6, -0.3, 0.3, 0.5, -0.2, 0.0],
    "wrist": [0.0, -0.6, 0.5, -0.4, 0.6, 0.3, 0.0],
    "gripper": [0.0, 0.015, -0.008, 0.015, -0.008, 0.01, 0.0],
}


def _q(v: np.ndarray, step: float) -> np.ndarray:
    return np.round(np.asarray(v, float) / step) * step


def build(out_dir: Path) -> list[Path]:
    """Write the model files into out_dir; returns their paths."""
    out_dir = Path(out_dir)
    (out_dir / "textures").mkdir(parents=True, exist_ok=True)
    tex_path = out_dir / TEXTURE
    tex_path.write_bytes(png_bytes(brushed_aluminium()))

    b = GltfBuilder("twin tools/make_arm.py")
    materials = {
        "servo_plastic": b.material("servo_plastic", [0.05, 0.05, 0.06, 1.0], roughness=0.35),
        "link_white": b.material("link_white", [0.86, 0.86, 0.84, 1.0], roughness=0.3),
        "aluminium": b.material(
            "aluminium",
            [0.91, 0.92, 0.93, 1.0],
            metallic=1.0,
            roughness=0.25,
            texture=b.image(TEXTURE),
        ),
        "cable_rubber": b.material("cable_rubber", [0.02, 0.02, 0.025, 1.0], roughness=0.6),
    }
    mesh_nodes = []
    for mat_name, parts in build_parts().items():
        part = merge(parts)
        n = len(part.positions)
        joints = np.zeros((n, 4), np.uint16)
        weights = np.zeros((n, 4), np.float32)
        blend = _q(part.blend, 1e-6)
        two = (blend > 0) & (part.bones[:, 0] != part.bones[:, 1])
        joints[:, 0] = part.bones[:, 0]
        joints[two, 1] = part.bones[two, 1]
        w1 = np.where(two, blend, 0.0).astype(np.float32)
        weights[:, 1] = w1
        weights[:, 0] = np.float32(1.0) - w1
        nrm = part.normals / np.sqrt(np.sum(part.normals**2, axis=1, keepdims=True))
        mesh = b.mesh(
            mat_name,
            positions=_q(part.positions, 1e-7),
            normals=_q(nrm, 1e-6),
            uvs=_q(part.uvs, 1e-6),
            joints=joints,
            weights=weights,
            indices=part.triangles,
            material=materials[mat_name],
        )
        mesh_nodes.append((mat_name, mesh))

    node_of: dict[str, int] = {}
    for name, _parent, t, extras in JOINTS:
        node_of[name] = b.node(name, translation=t, extras=extras)
    for name, _, _, _ in JOINTS:
        kids = [node_of[n] for n, p, _, _ in JOINTS if p == name]
        if kids:
            b.set_children(node_of[name], kids)
    ibm = np.tile(np.eye(4), (len(JOINTS), 1, 1))
    ibm[:, :3, 3] = -J
    skin = b.skin([node_of[n] for n in NAMES], ibm, name="arm", skeleton=node_of["base"])
    children = [node_of["base"]]
    for mat_name, mesh in mesh_nodes:
        children.append(b.node(f"{mat_name}_mesh", mesh=mesh, skin=skin))
    b.node(
        MODEL_NAME,
        children=children,
        root=True,
        extras={
            "model": "ROBOTIS OpenMANIPULATOR-X",
            "units": "metres",
            "up": "+Y",
            "forward": "+X",
        },
    )

    channels = []
    for name, values in DEMO.items():
        j = NAMES.index(name)
        kind, axis = JOINTS[j][3]["joint_type"], JOINTS[j][3]["axis"]
        if kind == "revolute":
            keys = [quat_axis_angle(axis, a) for a in values]
            channels.append((node_of[name], "rotation", DEMO_TIMES, keys, "LINEAR"))
        else:
            for jn, mult in ((name, 1.0), ("gripper_mirror", -1.0)):
                k = NAMES.index(jn)
                keys = [
                    list(np.asarray(JOINTS[k][2]) + np.asarray(axis) * v * mult) for v in values
                ]
                channels.append((node_of[jn], "translation", DEMO_TIMES, keys, "LINEAR"))
    b.animation("demo", channels)
    gltf, bin_path = b.write(out_dir / f"{MODEL_NAME}.gltf")
    return [gltf, bin_path, tex_path]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", type=Path, default=ROOT / "models", help="folder to write into (default: models/)"
    )
    parser.add_argument(
        "--check", action="store_true", help="build into a temporary folder and compare with --out"
    )
    args = parser.parse_args(argv)
    if args.check:
        with tempfile.TemporaryDirectory() as tmp:
            fresh = build(Path(tmp))
            bad = [
                p.relative_to(tmp)
                for p in fresh
                if not (args.out / p.relative_to(tmp)).is_file()
                or not filecmp.cmp(p, args.out / p.relative_to(tmp), shallow=False)
            ]
        for p in bad:
            print(f"differs from a fresh build: {args.out / p}")
        return 1 if bad else 0
    for p in build(args.out):
        print(f"wrote {p} ({p.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
