import numpy as np
import pytest

from twin.animation import Skeleton
from twin.ecs import EcsError, World
from twin.math import compose, quat_from_axis_angle
from twin.scene import (
    Camera,
    CameraSystem,
    GlobalTransform,
    JointRef,
    Rig,
    Transform,
    TransformSystem,
)


def test_components_query_and_errors():
    w = World()
    a = w.create_entity("a")
    b = w.create_entity("b")
    w.add(a, Transform())
    w.add(b, Transform())
    w.add(b, Camera())
    assert [e for e, _, _ in w.query(Transform, Camera)] == [b]
    assert w.find("b") == b and w.name(a) == "a"
    with pytest.raises(EcsError, match="already has a Transform"):
        w.add(a, Transform())
    with pytest.raises(EcsError, match="'a' has no Camera"):
        w.get(a, Camera)
    assert w.try_get(a, Camera) is None
    with pytest.raises(EcsError, match="unknown entity 99"):
        w.get(99, Transform)
    w.remove(b, Camera)
    assert not w.has(b, Camera)


def test_hierarchy_cycle_is_refused():
    w = World()
    a = w.create_entity("a")
    b = w.create_entity("b", parent=a)
    c = w.create_entity("c", parent=b)
    with pytest.raises(EcsError, match="cycle"):
        w.set_parent(a, c)
    with pytest.raises(EcsError, match="cycle"):
        w.set_parent(a, a)


def _trs(t, axis, angle, s=1.0):
    return Transform(np.array(t, float), quat_from_axis_angle(axis, angle), np.full(3, s))


def test_three_level_hierarchy_world_matrices_and_reparenting():
    w = World()
    w.add_system(TransformSystem())
    a = w.create_entity("a")
    b = w.create_entity("b", parent=a)
    c = w.create_entity("c", parent=b)
    ta = _trs([1, 0, 0], [0, 0, 1], np.pi / 2, 2.0)
    tb = _trs([0, 1, 0], [0, 1, 0], 0.3)
    tc = _trs([0, 0, 1], [1, 0, 0], -0.7)
    for e, t in ((a, ta), (b, tb), (c, tc)):
        w.add(e, t)
    w.update(0.0)

    def local(t):
        return compose(t.translation, t.rotation, t.scale)

    expected_c = local(ta) @ local(tb) @ local(tc)
    assert np.allclose(w.get(c, GlobalTransform).matrix, expected_c)
    # c's origin: b's origin (1 + R(90°)·2·(0,1,0)) → (-1, 0, 0) then more
    assert np.allclose(w.get(b, GlobalTransform).matrix[:3, 3], [-1.0, 0.0, 0.0])

    w.set_parent(c, a)
    w.update(0.0)
    assert np.allclose(w.get(c, GlobalTransform).matrix, local(ta) @ local(tc))
    w.set_parent(c, None)
    w.update(0.0)
    assert np.allclose(w.get(c, GlobalTransform).matrix, local(tc))


def test_systems_run_in_declared_order():
    w = World()
    ran = []

    class S:
        def __init__(self, tag, order):
            self.tag, self.order = tag, order

        def update(self, world, dt):
            ran.append(self.tag)

    w.add_system(S("late", 200))
    w.add_system(S("early", 10))
    w.add_system(S("mid", 100))
    w.update(0.1)
    assert ran == ["early", "mid", "late"]
    assert np.isclose(w.time, 0.1)


def test_rig_joint_entities_are_views_of_the_rig():
    sk = Skeleton(
        ["root", "arm"],
        [-1, 0],
        [[0, 0, 0], [0, 1, 0]],
        np.tile([0, 0, 0, 1.0], (2, 1)),
        np.ones((2, 3)),
        np.tile(np.eye(4), (2, 1, 1)),
        ["fixed", "revolute"],
        [[0, 0, 0], [0, 0, 1]],
    )
    w = World()
    w.add_system(TransformSystem())
    model = w.create_entity("model")
    w.add(model, Transform(translation=np.array([5.0, 0, 0])))
    rig = w.add(model, Rig(sk))
    joints = []
    parent = model
    for i, name in enumerate(sk.joint_names):
        j = w.create_entity(name, parent=parent)
        w.add(j, JointRef(model, i))
        w.add(j, GlobalTransform(rig.joint_world[i]))
        joints.append(j)
        parent = j
    tool = w.create_entity("tool", parent=joints[1])
    w.add(tool, Transform(translation=np.array([0, 0.5, 0])))
    rig.pose.assign(sk.pose_from_values([0.0, np.pi / 2]))
    w.update(0.0)
    assert np.allclose(w.get(joints[1], GlobalTransform).matrix[:3, 3], [5.0, 1.0, 0.0])
    # the tool hangs off the rotated joint: +Y local becomes −X
    assert np.allclose(w.get(tool, GlobalTransform).matrix[:3, 3], [4.5, 1.0, 0.0])


def test_camera_system_fills_view_and_projection():
    w = World()
    w.add_system(CameraSystem())
    cam = w.add(w.create_entity("cam"), Camera(eye=np.array([0, 0, 2.0]), target=np.zeros(3)))
    w.update(0.0)
    clip = cam.proj @ cam.view @ np.array([0, 0, 0, 1.0])
    assert np.allclose(clip[:2] / clip[3], 0.0)
    assert -1 < clip[2] / clip[3] < 1
    cam.projection = "orthographic"
    w.update(0.0)
    assert np.isclose(cam.proj[3, 3], 1.0)
