"""The stages of a frame: a system's ``order`` is one of these, so a frame's order is
named in one place (ties run in the order the systems were added)."""

from __future__ import annotations

from enum import IntEnum


class SystemStage(IntEnum):
    ANIMATE = 50  # clips sampled into rig poses
    DEVICES = 60  # arms: goals out (drive) or measured poses in (mirror), local or remote
    MEASURED = 65  # the measured arm's ghost posed from what the devices read
    TRANSFORM = 100  # world matrices of entities and rig joints
    CAMERA = 150  # view and projection matrices
    RENDER = 200  # the frame drawn
