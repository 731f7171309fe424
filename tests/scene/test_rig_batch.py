"""Many rigs of one skeleton: contiguous arrays with a view per rig, sampled and
posed in one call each, and the same result as each rig on its own."""

from __future__ import annotations

import numpy as np
import pytest

from twin.animation import AnimationPlayer, Clip, ClipSampler, Track
from twin.ecs import World
from twin.scene import AnimationSystem, JointRef, Rig, Transform, TransformSystem
from twin.scene.batch import rig_batches
from twin.scene.components import GlobalTransform


def _fleet(sk, n):
    w = World()
    w.add_system(AnimationSystem())
    w.add_system(TransformSystem())
    clip = Clip(
        "c",
        {
            "shoulder": Track([0, 1.0, 2.0], values=[0, 0.8, -0.4], value_kind="angle"),
            "finger": Track([0, 2.0], values=[0, 0.02], value_kind="position"),
        },
    )
    roots = []
    for k in range(n):
        e = w.create_entity(f"arm{k}")
        w.add(e, Transform(translation=np.array([0.5 * k, 0.0, -0.2 * k])))
        rig = w.add(e, Rig(sk))
        parent = e
        for i, name in enumerate(sk.joint_names):
            j = w.create_entity(name, parent=e if sk.parents[i] < 0 else parent)
            w.add(j, JointRef(e, i))
            parent = j
        w.add(e, AnimationPlayer(clip, playhead=0.13 * k))
        roots.append((e, rig))
    return w, clip, roots


def _expected(sk, clip, time, offset):
    root = np.eye(4)
    root[:3, 3] = offset
    return sk.world_matrices(ClipSampler(clip, sk).sample(time % clip.duration), root=root)


def test_each_rig_of_a_fleet_has_its_own_phase_and_place(arm_skeleton):
    sk = arm_skeleton
    w, clip, roots = _fleet(sk, 12)
    w.update(0.25)
    w.update(0.5)
    batch = rig_batches(w)[id(sk)]
    assert len(batch) == 12
    for k, (_, rig) in enumerate(roots):
        assert np.shares_memory(rig.joint_world, batch.joint_world)
        assert np.shares_memory(rig.pose.rotations, batch.pose.rotations)
        offset = [0.5 * k, 0.0, -0.2 * k]
        np.testing.assert_allclose(
            rig.joint_world, _expected(sk, clip, 0.75 + 0.13 * k, offset), atol=1e-12
        )
    # joint entities see their rig's row
    e0, rig0 = roots[3]
    joint = next(j for j, ref in w.query(JointRef) if ref.rig == e0 and ref.index == 2)
    np.testing.assert_array_equal(w.get(joint, GlobalTransform).matrix, rig0.joint_world[2])


def test_an_arm_added_later_and_a_pose_assigned_take_effect(arm_skeleton):
    sk = arm_skeleton
    w, clip, roots = _fleet(sk, 3)
    w.update(0.1)
    late = w.create_entity("late")
    w.add(late, Transform(translation=np.array([0.0, 1.0, 0.0])))
    late_rig = w.add(late, Rig(sk))
    w.update(0.1)
    assert len(rig_batches(w)[id(sk)]) == 4
    # not animated: a pose given to the rig is what forward kinematics uses
    late_rig.pose = sk.pose_from_values([0, 0.3, 0.2, 0.1, 0.01, 0])
    w.update(0.1)
    root = np.eye(4)
    root[:3, 3] = [0.0, 1.0, 0.0]
    want = sk.world_matrices(sk.pose_from_values([0, 0.3, 0.2, 0.1, 0.01, 0]), root=root)
    np.testing.assert_allclose(late_rig.joint_world, want, atol=1e-12)
    # the animated arms kept their poses through the rebuild
    for k, (_, rig) in enumerate(roots):
        np.testing.assert_allclose(
            rig.joint_world,
            _expected(sk, clip, 0.3 + 0.13 * k, [0.5 * k, 0, -0.2 * k]),
            atol=1e-12,
        )


def test_transforms_edited_in_place_or_assigned_move_their_entity_for_every_system():
    w = World()
    w.add_system(TransformSystem())
    a = w.create_entity("a")
    b = w.create_entity("b", parent=a)
    ta = w.add(a, Transform(translation=[1.0, 0.0, 0.0]))
    tb = w.add(b, Transform(translation=np.array([0.0, 2.0, 0.0])))
    w.update(0.0)
    np.testing.assert_allclose(w.get(b, GlobalTransform).matrix[:3, 3], [1, 2, 0])
    ta.translation[0] = 5.0  # in place
    w.update(0.0)
    np.testing.assert_allclose(w.get(b, GlobalTransform).matrix[:3, 3], [5, 2, 0])
    tb.translation = [0.0, 0.0, 3.0]  # assigned
    tb.scale = np.full(3, 2.0)
    other = TransformSystem()  # a second system on the same World (as frames() makes)
    other.update(w, 0.0)
    np.testing.assert_allclose(w.get(b, GlobalTransform).matrix[:3, 3], [5, 0, 3])
    ta.translation = [7.0, 0.0, 0.0]
    w.update(0.0)  # the World's own system sees the edit made after the other planned
    np.testing.assert_allclose(w.get(b, GlobalTransform).matrix[:3, 3], [7, 0, 3])
    np.testing.assert_allclose(w.get(b, GlobalTransform).matrix[:3, :3], 2 * np.eye(3))


def _playhead_reference(playhead, speed, playing, loop, duration, steps):
    """A player's playhead after steps (dt each), one step at a time in plain floats."""
    for dt in steps:
        if not playing:
            continue
        playhead += dt * speed
        if loop == "once" and (
            (speed >= 0 and playhead >= duration) or (speed < 0 and playhead <= 0)
        ):
            playhead, playing = min(max(playhead, 0.0), duration), False
    return playhead, playing


def test_a_group_of_players_advances_together_as_each_would_alone(arm_skeleton):
    """Players of one clip on one skeleton share one state array; every loop mode,
    speed and pause state advances as a lone player's would, edits through a player
    between frames take effect, and each rig gets the pose at its own time."""
    sk = arm_skeleton
    w, clip, roots = _fleet(sk, 9)
    players = [w.get(e, AnimationPlayer) for e, _ in roots]
    setups = [
        (0.0, 1.0, True, "once"),
        (1.5, -1.0, True, "once"),  # backwards into the start
        (0.3, 2.5, True, "pingpong"),
        (0.0, 1.0, False, "repeat"),  # paused
        (7.9, 0.5, True, "repeat"),
        (-0.4, 1.0, True, "pingpong"),
        (1.0, 0.0, True, "once"),
        (0.2, -3.0, True, "repeat"),
        (1.99, 1.0, True, "once"),
    ]
    for p, (playhead, speed, playing, loop) in zip(players, setups, strict=True):
        p.playhead, p.speed, p.playing, p.loop = playhead, speed, playing, loop
    steps = [0.1, 0.25, 0.016, 0.9, 0.8]
    for dt in steps:
        w.update(dt)
    players[3].play()  # edits between frames reach the group's arrays
    players[5].seek(1.25)
    players[7].speed = 1.0
    w.update(0.2)
    for k, (p, (_, rig)) in enumerate(zip(players, roots, strict=True)):
        playhead, playing = _playhead_reference(*setups[k], clip.duration, steps)
        if k == 3:
            playing = True
        playhead = {5: 1.25}.get(k, playhead)
        speed = 1.0 if k == 7 else setups[k][1]
        playhead, playing = _playhead_reference(
            playhead, speed, playing, setups[k][3], clip.duration, [0.2]
        )
        assert p.playhead == pytest.approx(playhead, abs=1e-12) and p.playing == playing
        want = sk.world_matrices(ClipSampler(clip, sk).sample(p.time), root=None)
        root = w.get(roots[k][0], Transform).translation
        np.testing.assert_allclose(rig.joint_world[:, :3, :3], want[:, :3, :3], atol=1e-12)
        np.testing.assert_allclose(rig.joint_world[:, :3, 3], want[:, :3, 3] + root, atol=1e-12)
    assert not players[0].playing and players[0].time == clip.duration
    assert not players[1].playing and players[1].time == 0.0


def test_a_second_animation_system_on_the_world_leaves_the_first_in_charge(arm_skeleton):
    """Headless frames() runs a system of its own on the scene's World: afterwards the
    World's own system still advances the players it holds and poses their rigs."""
    sk = arm_skeleton
    w, clip, roots = _fleet(sk, 4)
    players = [w.get(e, AnimationPlayer) for e, _ in roots]
    w.update(0.05)
    w.update(0.05)  # the World's structure settles (the first frame adds components)
    version = w.version
    AnimationSystem().update(w, 0.0)
    players[2].seek(1.0)
    w.update(0.25)
    w.update(0.25)
    assert w.version == version
    for k, (p, (e, rig)) in enumerate(zip(players, roots, strict=True)):
        want = 1.5 if k == 2 else 0.6 + 0.13 * k
        assert p.playhead == pytest.approx(want, abs=1e-12)
        expected = _expected(sk, clip, want, w.get(e, Transform).translation)
        np.testing.assert_allclose(rig.joint_world, expected, atol=1e-12)
