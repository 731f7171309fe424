"""Rig pose ⇄ servo ticks, vectorised over the configured joints.

Forward (drive): a revolute joint's value is the twist of its bone's local rotation
about the joint axis relative to rest (swing-twist, Skeleton.joint_values); a
prismatic joint's value is its bone's translation along the axis relative to rest,
turned into a servo angle by the config's ratio. Then direction and zero offset
give ticks: ticks = zero + direction × angle × ticks_per_rev / 2π.

Inverse (mirror): ticks → servo angle → joint value → Pose, with mimic joints
(the OpenMANIPULATOR-X's second finger) following their source."""

from __future__ import annotations

import numpy as np

from twin.animation.skeleton import JointType, Pose, Skeleton
from twin.errors import ConfigError
from twin.hardware.config import ArmConfig
from twin.math import quat_conj, quat_mul, quat_rotate


class JointMap:
    def __init__(self, skeleton: Skeleton, config: ArmConfig):
        self.skeleton = skeleton
        self.config = config
        self.arrays = config.arrays
        where = str(config.path) if config.path else "<config>"
        index, ratio = [], []
        for i, j in enumerate(config.joints):
            key = f"joints[{i}] ({j.name})"
            if j.name not in skeleton.joint_names:
                raise ConfigError(
                    f"{where}: {key}.name: the model has no joint {j.name!r}; its joints are "
                    + ", ".join(skeleton.joint_names)
                )
            k = skeleton.joint_names.index(j.name)
            kind = skeleton.joint_types[k]
            if kind == JointType.FIXED:
                raise ConfigError(
                    f"{where}: {key}.name: joint {j.name!r} is fixed in the model; a servo "
                    "can only drive a revolute or prismatic joint"
                )
            if kind == JointType.PRISMATIC and j.ratio is None:
                raise ConfigError(
                    f"{where}: {key}.ratio_deg_per_m: is missing; joint {j.name!r} is "
                    "prismatic, so the servo angle is its slide × ratio (degrees per metre)"
                )
            if kind == JointType.REVOLUTE and j.ratio is not None:
                raise ConfigError(
                    f"{where}: {key}.ratio_deg_per_m: only for prismatic joints; "
                    f"{j.name!r} is revolute"
                )
            if k in skeleton.mimic:
                src = skeleton.joint_names[skeleton.mimic[k][0]]
                raise ConfigError(
                    f"{where}: {key}.name: joint {j.name!r} mimics {src!r} in the model; "
                    f"map {src!r} instead"
                )
            index.append(k)
            ratio.append(1.0 if kind == JointType.REVOLUTE else j.ratio)
        self.index = np.array(index, dtype=np.int64)  # (J,) skeleton joint of each servo
        self.ratio = np.array(ratio, dtype=float)  # servo rad per joint unit
        self.names = config.joint_names
        self.types = [skeleton.joint_types[k] for k in index]
        self.revolute = np.array([t == JointType.REVOLUTE for t in self.types])
        # The hot path's form of the same maths. With r = conj(rest) ⊗ q, the twist angle
        # about axis a is 2·atan2(r_xyz · a, r_w) (swing-twist; scale-free, so no
        # normalising), and r is linear in q: r_xyz · a = q · U and r_w = q · W.
        # A slide is a · conj(rest)(t − t_rest) = t · B − c with B = rest(a).
        rest_q = skeleton.rest_rotations[self.index]
        assert skeleton.joint_axes is not None, "Skeleton.__post_init__ fills in the axes"
        axes = skeleton.joint_axes[self.index]
        axes = axes / np.linalg.norm(axes, axis=-1, keepdims=True)
        eye = np.eye(4)
        self._u = np.sum(quat_mul(quat_conj(rest_q)[:, None, :], eye[None])[..., :3]
                         * axes[:, None, :], axis=-1)  # fmt: skip
        self._w = quat_mul(quat_conj(rest_q)[:, None, :], eye[None])[..., 3]
        self._b = quat_rotate(rest_q, axes)
        self._c = np.sum(skeleton.rest_translations[self.index] * self._b, axis=-1)

    # forward: pose -> servo

    def joint_values(self, pose: Pose) -> np.ndarray:
        """(..., J) joint values (rad or m) of the configured joints (Skeleton.joint_values:
        swing-twist about each axis relative to rest; slide along it)."""
        return self.skeleton.joint_values(pose)[..., self.index]

    def fast_joint_values(self, pose: Pose) -> np.ndarray:
        """joint_values with precomputed per-joint vectors: the bus loop's form."""
        q = pose.rotations[..., self.index, :]
        angle = 2.0 * np.arctan2(np.sum(q * self._u, axis=-1), np.sum(q * self._w, axis=-1))
        angle = (angle + np.pi) % (2 * np.pi) - np.pi
        slide = np.sum(pose.translations[..., self.index, :] * self._b, axis=-1) - self._c
        return np.where(self.revolute, angle, slide)

    def servo_angles(self, pose: Pose) -> np.ndarray:
        return self.joint_values(pose) * self.ratio

    def target_ticks(self, pose: Pose) -> np.ndarray:
        """Unrounded, unclamped ticks the pose asks for (the safety layer limits them)."""
        return self.arrays.angles_to_ticks(self.fast_joint_values(pose) * self.ratio)

    def goal_ticks(self, pose: Pose) -> np.ndarray:
        """Ticks for the pose, rounded and clamped to the joint limits (no rate limit)."""
        t = np.rint(self.target_ticks(pose))
        return np.clip(t, self.arrays.tick_lo, self.arrays.tick_hi).astype(np.int64)

    # inverse: servo -> pose

    def angles_from_ticks(self, ticks) -> np.ndarray:
        return self.arrays.ticks_to_angles(ticks)

    def values_from_ticks(self, ticks) -> np.ndarray:
        return self.angles_from_ticks(ticks) / self.ratio

    def pose_from_ticks(self, ticks, base: Pose | None = None) -> Pose:
        """The pose with the configured joints at the servos' positions (..., J).

        Other joints keep base's values (default: rest); mimic joints follow."""
        values = self.values_from_ticks(ticks)
        return self.pose_from_values(values, base)

    def pose_from_values(self, values, base: Pose | None = None) -> Pose:
        values = np.asarray(values, dtype=float)
        lead = values.shape[:-1]
        if base is not None:
            full = np.broadcast_to(
                self.skeleton.joint_values(base), lead + (self.skeleton.joint_count,)
            ).copy()
        else:
            full = np.zeros(lead + (self.skeleton.joint_count,))
        full[..., self.index] = values
        pose = self.skeleton.pose_from_values(full, base=base)
        self.skeleton.apply_mimic(pose)
        return pose
