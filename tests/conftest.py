import numpy as np
import pytest

from twin.animation import Skeleton


@pytest.fixture
def arm_skeleton():
    """A small arm: fixed base, yaw about +Y, two pitches about +Z, a slider and its mimic."""
    names = ["base", "yaw", "shoulder", "elbow", "finger", "finger_mirror"]
    return Skeleton(
        names,
        [-1, 0, 1, 2, 3, 3],
        [[0, 0, 0], [0, 0.05, 0], [0, 0.03, 0], [0.02, 0.13, 0], [0.12, 0, 0], [0.12, 0, 0]],
        np.tile([0, 0, 0, 1.0], (6, 1)),
        np.ones((6, 3)),
        np.tile(np.eye(4), (6, 1, 1)),
        ["fixed", "revolute", "revolute", "revolute", "prismatic", "prismatic"],
        [[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]],
        mimic={5: (4, -1.0)},
    )
