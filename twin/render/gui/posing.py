"""The viewer's posing actions: joint sliders (degrees or millimetres) and free joints'
rotations, keyed into the clip at the selected keyframe (or one added now), or set on
the rig's pose where there is no clip.
"""

from __future__ import annotations

import math

import numpy as np

from twin.animation.clip import ValueKind
from twin.animation.skeleton import JointType
from twin.animation.skeleton import free_joints as skeleton_free_joints
from twin.animation.units import from_display, to_display
from twin.errors import TwinError
from twin.math import quat_conj, quat_mul
from twin.math.euler import euler_xyz_from_quat, quat_from_euler_xyz
from twin.render.gui.playback import PlaybackActions


class PoseActions(PlaybackActions):
    """Joint values and free-joint rotations, edited through the clip's keys."""

    def slider_range(self, joint: str) -> tuple[float, float]:
        """A joint slider's range in degrees or millimetres (the joint's limits)."""
        sk = self.skeleton
        kind = sk.joint_types[sk.index(joint)]
        revolute = kind == JointType.REVOLUTE
        lo, hi = self.joint_limits.get(joint, (-math.pi, math.pi) if revolute else (-0.05, 0.05))
        return to_display(lo, kind), to_display(hi, kind)

    def joint_value(self, joint: str) -> float:
        """The joint's value in the shown pose: degrees (revolute) or mm (prismatic)."""
        sk = self.skeleton
        j = sk.index(joint)
        v = float(sk.joint_values(self.rig.pose)[j])
        return to_display(v, sk.joint_types[j])

    def set_joint_value(self, joint: str, value: float) -> None:
        """Set a joint (degrees for revolute, millimetres for prismatic) in the selected
        keyframe, or — with no keyframe selected — in a keyframe added at the current
        time. Without a clip, the rig's pose is set directly."""
        sk = self.skeleton
        j = sk.index(joint)
        kind = sk.joint_types[j]
        if kind == JointType.FIXED:
            raise TwinError(f"joint {joint!r} is fixed")
        v = from_display(value, kind)
        clip = self.clip
        if clip is None:
            values = sk.joint_values(self.rig.pose)
            values[j] = v
            pose = sk.pose_from_values(values, base=self.rig.pose)
            sk.apply_mimic(pose)
            self.rig.pose.assign(pose)
            return
        player = self.player
        assert player is not None  # a clip is its player's
        t = self.selected_time
        if t is None:
            t = self.add_keyframe()
        self.pause()
        self.seek(t)
        pose = player.sample(sk, at=t)
        values = sk.joint_values(pose)
        values[j] = v
        new = sk.pose_from_values(values, base=pose)
        track = clip.tracks.get(joint)
        if track is None:
            clip.set_key(joint, t, value_kind=ValueKind.of(kind), value=v)
        elif track.values is not None:
            clip.set_key(joint, t, value=v)
        else:
            keys = {}
            if track.rotations is not None:
                keys["rotation"] = new.rotations[j]
            if track.translations is not None:
                keys["translation"] = new.translations[j]
            if not keys:
                keys["value"] = v
            clip.set_key(joint, t, **keys)
        # show it now, not only after the next AnimationSystem update
        player.sampler(sk).sample_into(player.time, self.rig.pose)

    def free_joints(self) -> list[str]:
        """Joints posed by a rotation (a character's bones; see skeleton.free_joints)."""
        return skeleton_free_joints(self.skeleton)

    def free_rotation(self, joint: str) -> np.ndarray:
        """The joint's rotation from rest in the shown pose, intrinsic XYZ degrees."""
        sk = self.skeleton
        j = sk.index(joint)
        rel = quat_mul(quat_conj(sk.rest_rotations[j]), self.rig.pose.rotations[j])
        return np.degrees(euler_xyz_from_quat(rel))

    def set_free_rotation(self, joint: str, xyz_deg) -> None:
        """Rotate a free joint from rest by X, Y, Z degrees (intrinsic XYZ): in the
        selected keyframe, or one added at the current time; without a clip, the
        rig's pose directly."""
        sk = self.skeleton
        if joint not in self.free_joints():
            raise TwinError(f"joint {joint!r} is not a free joint")
        j = sk.index(joint)
        q = quat_mul(sk.rest_rotations[j], quat_from_euler_xyz(np.radians(xyz_deg)))
        clip = self.clip
        if clip is None:
            self.rig.pose.rotations[j] = q
            return
        track = clip.tracks.get(joint)
        if track is not None and track.rotations is None:
            raise TwinError(f"the clip's track for {joint!r} has no rotation keys")
        player = self.player
        assert player is not None  # a clip is its player's
        t = self.selected_time
        if t is None:
            t = self.add_keyframe()
        self.pause()
        self.seek(t)
        clip.set_key(joint, t, rotation=q)
        player.sampler(sk).sample_into(player.time, self.rig.pose)
