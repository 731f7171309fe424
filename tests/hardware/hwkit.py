"""Test helpers: an OpenMANIPULATOR-X-like skeleton and a simulated bus for a config."""

from __future__ import annotations

import numpy as np

from twin.animation.skeleton import Skeleton
from twin.math import quat_from_axis_angle

JOINTS = ["base", "base_yaw", "shoulder", "elbow", "wrist", "gripper", "gripper_mirror"]


def omx_skeleton(tilted_rest: bool = True) -> Skeleton:
    """The bundled model's joint layout: base (fixed), base_yaw (+Y), shoulder/elbow/wrist
    (pitch about +Z), gripper (prismatic) and gripper_mirror (mimic of gripper × -1).

    With tilted_rest the elbow's rest rotation is not identity, so joint values are
    measured relative to rest."""
    n = len(JOINTS)
    rest_r = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    if tilted_rest:
        rest_r[3] = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.radians(20.0))
    return Skeleton(
        joint_names=list(JOINTS),
        parents=np.array([-1, 0, 1, 2, 3, 4, 4]),
        rest_translations=np.array(
            [
                [0, 0, 0],
                [0.012, 0.017, 0],
                [0, 0.0595, 0],
                [0.024, 0.128, 0],
                [0.124, 0, 0],
                [0.0817, 0, 0.021],
                [0.0817, 0, -0.021],
            ],
            dtype=float,
        ),  # fmt: skip
        rest_rotations=rest_r,
        rest_scales=np.ones((n, 3)),
        inverse_bind=np.tile(np.eye(4), (n, 1, 1)),
        joint_types=[
            "fixed",
            "revolute",
            "revolute",
            "revolute",
            "revolute",
            "prismatic",
            "prismatic",
        ],  # fmt: skip
        joint_axes=np.array(
            [[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]],
            dtype=float,
        ),
        mimic={6: (5, -1.0)},
    )


def default_toml() -> str:
    from twin.hardware.config import default_config_path

    return default_config_path().read_text(encoding="utf-8")


def with_joints(config, **changes):
    """The config with every joint changed (dataclasses.replace on each JointConfig)."""
    import dataclasses

    return config.replace(joints=[dataclasses.replace(j, **changes) for j in config.joints])


def wait_until(predicate, timeout: float = 3.0, poll: float = 0.002) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll)
    return predicate()


class CycleLog:
    """Records what the system sent each cycle (on_cycle hook): goals and their clip time."""

    def __init__(self):
        import threading

        self.lock = threading.Lock()
        self.goals: list = []
        self.times: list = []
        self.states: list = []

    def __call__(self, system) -> None:
        with self.lock:
            self.goals.append(system.goal_ticks.copy())
            self.times.append(system.animation_time)
            self.states.append(system.state)

    def arrays(self):
        import numpy as np

        with self.lock:
            return np.array(self.goals), list(self.times), list(self.states)
