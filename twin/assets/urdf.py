"""Import a URDF or xacro robot description as a Model (the same Skeleton,
SkinnedMesh and Material that assimp models give), so the ECS, renderer,
animation and hardware need nothing new.

yourdfpy parses the URDF; `.xacro` files are expanded first (twin.assets.xacro_doc);
package://, file:// and relative URIs resolve through twin.assets.packages.

Rules:

* One bone per link, depth-first from the root link in file order (parents
  first). A bone is named after the URDF joint that moves its link (what a joint
  map and ``--pose joint2=30`` name); the root link's bone after the link. Its rest
  transform is the joint's <origin>; its axis the joint's <axis> (normalised).
* URDF is Z up, twin Y up: the root bone's rest rotation is −90° about X, so every
  link frame is C · (the URDF's own forward kinematics), C = Rx(−90°).
* Joint types: revolute, continuous (a revolute joint without limits), prismatic,
  fixed (kept as a frame). floating and planar are refused. mimic joints follow
  their joint × multiplier + offset.
* Node metadata as glTF extras give it (Model.joint_extras): joint_type, axis,
  limits [lo, hi] (rad or m), velocity_limit (rad/s or m/s), effort, mimic
  {joint, multiplier, offset}, urdf_joint, urdf_type, link, parent_link.
* Visuals: <mesh> files through libassimp (STL, DAE, OBJ, ...) with their scale;
  COLLADA as ROS reads it (the file's unit applies, its up axis does not: RViz
  ignores it too); <box>, <cylinder>, <sphere> generated (trimesh, which yourdfpy
  brings). Each visual sits at its <origin> and is skinned rigidly to its link's
  bone. A visual's <material> (its own or the robot's by name: colour, texture)
  wins over the mesh file's materials.
* Errors name the file and the element: joint cycles, several roots, unknown joint
  types, links or joints a joint names that do not exist, a missing mesh (with
  where it looked), broken xacro."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from twin.animation.skeleton import JointType, Skeleton, SkeletonError
from twin.assets.model import MAX_INFLUENCES, MAX_JOINTS, Material, Model, SkinnedMesh
from twin.assets.packages import PackageResolver
from twin.assets.urdf_visuals import MeshLoader, UrdfVisuals
from twin.assets.xacro_doc import expand, is_xacro
from twin.errors import ModelError
from twin.math import DecomposeError, decompose

#: URDF (Z up) to twin (Y up): a rotation of −90° about X.
Z_UP_TO_Y_UP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
# the URDF joint types a rig takes: continuous becomes revolute without limits
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
URDF_SUFFIXES = (".urdf", ".xacro")
_DEFAULT_COLOR = np.array([0.75, 0.75, 0.75, 1.0])


def is_urdf(path) -> bool:
    """Whether path names a URDF or xacro description (by its extension)."""
    return Path(path).suffix.lower() in URDF_SUFFIXES


def urdf_text(path: Path, resolver: PackageResolver, xacro_args=None) -> str:
    """The URDF XML of path (a .xacro is expanded first)."""
    if is_xacro(path):
        return expand(path, resolver, xacro_args)
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: cannot be read ({exc})") from None


def load_urdf(
    path,
    *,
    name: str | None = None,
    package_paths: dict[str, Path] | None = None,
    xacro_args: dict[str, str] | None = None,
    load_mesh: MeshLoader,
) -> Model:
    """Import the URDF / xacro file at path as a Model. See the module notes.

    load_mesh loads a visual's <mesh> file (twin.assets.load passes load_model)."""
    path = Path(path)
    resolver = PackageResolver(path, dict(package_paths or {}))
    text = urdf_text(path, resolver, xacro_args)
    robot = _parse(path, text)
    return _Builder(path, robot, resolver, name, load_mesh).model()


def _parse(path: Path, text: str):
    """yourdfpy's Robot of the URDF text, after the structural checks yourdfpy
    would answer with a bare KeyError or AttributeError."""
    from lxml import etree

    try:
        root = etree.fromstring(text.encode("utf-8"), etree.XMLParser(remove_comments=True))
    except etree.XMLSyntaxError as exc:
        raise ModelError(f"{path}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: the root element is <{root.tag}>, not <robot>")
    for k, el in enumerate(root.findall("link")):
        if not el.get("name"):
            raise ModelError(f"{path}: <link> number {k + 1} has no name")
    for k, el in enumerate(root.findall("joint")):
        jname = el.get("name")
        if not jname:
            raise ModelError(f"{path}: <joint> number {k + 1} has no name")
        for tag in ("parent", "child"):
            sub = el.find(tag)
            if sub is None or not sub.get("link"):
                raise ModelError(f'{path}: <joint name="{jname}">: needs <{tag} link="..."/>')
    try:
        import yourdfpy

        urdf = yourdfpy.URDF.load(
            io.BytesIO(etree.tostring(root)), build_scene_graph=False, load_meshes=False
        )
    except (ValueError, TypeError, AttributeError, KeyError, IndexError) as exc:
        raise ModelError(f"{path}: not a valid URDF ({type(exc).__name__}: {exc})") from None
    return urdf.robot


def _joint_el(joint) -> str:
    return f'<joint name="{joint.name}">'


class _Builder:
    def __init__(
        self,
        path: Path,
        robot,
        resolver: PackageResolver,
        name: str | None,
        load_mesh: MeshLoader,
    ):
        self.path, self.robot, self.resolver = path, robot, resolver
        self.model_name = name or robot.name or path.name.split(".")[0]
        self.warnings: list[str] = []
        self.visuals = UrdfVisuals(path, robot, resolver, self.warnings, load_mesh)

    def fail(self, message: str):
        raise ModelError(f"{self.path}: {message}")

    # structure

    def tree(self):
        """(link order parents first, {link: joint that moves it})."""
        links = [link.name for link in self.robot.links]
        if not links:
            self.fail("the robot has no <link>")
        dup = sorted({n for n in links if links.count(n) > 1})
        if dup:
            self.fail(f"several <link> elements share a name: {', '.join(dup)}")
        names = [j.name for j in self.robot.joints]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            self.fail(f"several <joint> elements share a name: {', '.join(dup)}")
        known = set(links)
        parent_joint: dict[str, object] = {}
        children: dict[str, list] = {n: [] for n in links}
        for j in self.robot.joints:
            for role, link in (("parent", j.parent), ("child", j.child)):
                if link not in known:
                    self.fail(f'{_joint_el(j)}: {role} link "{link}" is not a <link> of the robot')
            if j.type not in JOINT_TYPES:
                if j.type in ("floating", "planar"):
                    self.fail(
                        f"{_joint_el(j)}: type {j.type!r} is not supported (only "
                        f"{', '.join(JOINT_TYPES)}); make it fixed"
                    )
                self.fail(
                    f"{_joint_el(j)}: unknown joint type {j.type!r}; "
                    f"a URDF joint is {', '.join(JOINT_TYPES)}, floating or planar"
                )
            if j.child == j.parent:
                self.fail(f'{_joint_el(j)}: joins link "{j.child}" to itself (a joint cycle)')
            if j.child in parent_joint:
                other = parent_joint[j.child]
                self.fail(
                    f'{_joint_el(j)}: link "{j.child}" already has a parent joint '
                    f"{_joint_el(other)}; a link has one parent (a joint cycle or a "
                    "closed chain, which URDF cannot describe)"
                )
            parent_joint[j.child] = j
            children[j.parent].append(j)
        roots = [n for n in links if n not in parent_joint]
        if not roots:
            self.fail(
                "every link is the child of a joint: the joints form a cycle "
                f"({self._cycle(parent_joint)})"
            )
        if len(roots) > 1:
            self.fail(
                f"{len(roots)} root links ({', '.join(roots)}): a robot has one root "
                "link that no joint moves; join the others with a fixed joint"
            )
        order: list[str] = []
        stack = [roots[0]]
        while stack:
            link = stack.pop()
            order.append(link)
            stack.extend(j.child for j in reversed(children[link]))
        unreached = [n for n in links if n not in set(order)]
        if unreached:
            self.fail(
                f"the joints form a cycle ({self._cycle(parent_joint, unreached[0])}), "
                f"cut off from the root link {roots[0]!r}"
            )
        return order, parent_joint

    @staticmethod
    def _cycle(parent_joint, start=None) -> str:
        link = start if start is not None else next(iter(parent_joint))
        seen: list = []
        while link in parent_joint and parent_joint[link] not in seen:
            seen.append(parent_joint[link])
            link = parent_joint[link].parent
        return " → ".join(f'joint "{j.name}"' for j in seen)

    def skeleton(self, order, parent_joint):
        n = len(order)
        if n > MAX_JOINTS:
            self.fail(f"{n} links; the renderer supports at most {MAX_JOINTS}")
        root = order[0]
        bone_of = {link: k for k, link in enumerate(order)}
        joint_names = [j.name for j in self.robot.joints]
        names = [root if root not in joint_names else f"{root} (root)"]
        names += [parent_joint[link].name for link in order[1:]]
        parents = np.full(n, -1, np.int64)
        local = np.tile(np.eye(4), (n, 1, 1))
        local[0] = Z_UP_TO_Y_UP
        types = [JointType.FIXED] * n
        axes = np.zeros((n, 3))
        limits: dict[str, tuple[float, float]] = {}
        extras: dict[str, dict] = {names[0]: {"joint_type": str(JointType.FIXED), "link": root}}
        by_joint: dict[str, int] = {}
        for k, link in enumerate(order[1:], start=1):
            j = parent_joint[link]
            by_joint[j.name] = k
            parents[k] = bone_of[j.parent]
            origin = np.eye(4) if j.origin is None else np.asarray(j.origin, float)
            if origin.shape != (4, 4) or not np.all(np.isfinite(origin)):
                self.fail(f"{_joint_el(j)}: <origin> is not finite")
            local[k] = origin
            kind = JointType.REVOLUTE if j.type == "continuous" else JointType(j.type)
            types[k] = kind
            ex: dict = {
                "joint_type": str(kind),
                "urdf_joint": j.name,
                "urdf_type": j.type,
                "link": link,
                "parent_link": j.parent,
            }
            if kind != JointType.FIXED:
                axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), float)
                norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
                if not (math.isfinite(norm) and norm > 1e-9):
                    self.fail(
                        f"{_joint_el(j)}: <axis xyz> must be a non-zero vector, got {j.axis!r}"
                    )
                axes[k] = axis / norm
                ex["axis"] = axes[k].tolist()
                lim = j.limit
                if lim is not None and lim.velocity is not None:
                    ex["velocity_limit"] = float(lim.velocity)
                if lim is not None and lim.effort is not None:
                    ex["effort"] = float(lim.effort)
                if j.type in (JointType.REVOLUTE, JointType.PRISMATIC):
                    if lim is None or lim.lower is None or lim.upper is None:
                        self.warnings.append(
                            f"{_joint_el(j)}: no <limit lower upper>; treated as unlimited"
                        )
                    else:
                        lo, hi = float(lim.lower), float(lim.upper)
                        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                            self.fail(
                                f"{_joint_el(j)}: <limit> lower {lo} must not exceed upper {hi}"
                            )
                        limits[names[k]] = (lo, hi)
                        ex["limits"] = [lo, hi]
            extras[names[k]] = ex
        mimic, mimic_offset = {}, {}
        for k, link in enumerate(order[1:], start=1):
            j = parent_joint[link]
            if j.mimic is None:
                continue
            if types[k] == JointType.FIXED:
                self.warnings.append(f"{_joint_el(j)}: <mimic> on a fixed joint ignored")
                continue
            src = by_joint.get(j.mimic.joint)
            if src is None:
                self.fail(f'{_joint_el(j)}: <mimic joint="{j.mimic.joint}">: no such joint')
            if types[src] == JointType.FIXED or src == k:
                self.fail(
                    f'{_joint_el(j)}: <mimic joint="{j.mimic.joint}">: must name '
                    "another moving joint"
                )
            if parent_joint[order[src]].mimic is not None:
                self.fail(
                    f'{_joint_el(j)}: <mimic joint="{j.mimic.joint}">: that joint '
                    "mimics another; mimic the joint it follows"
                )
            mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
            off = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
            mimic[k] = (src, mult)
            if off:
                mimic_offset[k] = off
            extras[names[k]]["mimic"] = {"joint": names[src], "multiplier": mult, "offset": off}
        try:
            t, q, s = decompose(local, tol=1e-6)
        except DecomposeError as exc:
            self.fail(f"a joint <origin> is not a rotation and translation ({exc})")
        try:
            skel = Skeleton(
                names, parents, t, q, s, np.zeros((n, 4, 4)), types, axes, mimic, mimic_offset
            )
        except SkeletonError as exc:
            self.fail(str(exc))
        rest = skel.world_matrices(skel.rest_pose())
        skel.inverse_bind = np.linalg.inv(rest)
        return skel, limits, extras, rest

    # the model

    def model(self) -> Model:
        order, parent_joint = self.tree()
        skel, limits, extras, rest = self.skeleton(order, parent_joint)
        links = {link.name: link for link in self.robot.links}
        meshes: list[SkinnedMesh] = []
        for bone, link_name in enumerate(order):
            link = links[link_name]
            for v, visual in enumerate(link.visuals):
                origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, float)
                to_model = rest[bone] @ origin
                own = self.visuals.urdf_material(visual, link_name)
                for label, pos, nrm, uvs, idx, mat in self.visuals.visual_meshes(visual, link_name):
                    material = own
                    if material is None and mat is not None:
                        material = self.visuals.material(mat[0], lambda m=mat[1]: m)
                    if material is None:
                        material = self.visuals.material(
                            ("default",), lambda: Material("default", _DEFAULT_COLOR.copy())
                        )
                    n = len(pos)
                    joints = np.zeros((n, MAX_INFLUENCES), np.int32)
                    joints[:, 0] = bone
                    weights = np.zeros((n, MAX_INFLUENCES), np.float32)
                    weights[:, 0] = 1.0
                    p = pos @ to_model[:3, :3].T + to_model[:3, 3]
                    nn = nrm @ to_model[:3, :3].T  # rigid: rotation only
                    suffix = f"/{v}" if len(link.visuals) > 1 else ""
                    meshes.append(
                        SkinnedMesh(
                            name=f"{link_name}{suffix}:{label}",
                            positions=p.astype(np.float32),
                            normals=nn.astype(np.float32),
                            uvs=np.asarray(uvs, np.float32),
                            joints=joints,
                            weights=weights,
                            indices=np.asarray(idx, np.uint32),
                            material=material,
                        )
                    )
        for m in meshes:
            if not (np.all(np.isfinite(m.positions)) and np.all(np.isfinite(m.normals))):
                self.fail(f"mesh {m.name!r} has NaN or infinite vertices")
        if not meshes:
            self.warnings.append("no <visual> geometry: the model has frames only")
        return Model(
            path=self.path,
            name=self.model_name,
            skeleton=skel,
            meshes=meshes,
            materials=self.visuals.materials or [Material("default", _DEFAULT_COLOR.copy())],
            clips={},
            joint_limits=limits,
            joint_extras=extras,
            warnings=self.warnings,
        )
