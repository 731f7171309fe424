"""The viewer's view actions: camera, light and material edits, and the view modes
(texture, wireframe, bone weights, ghosts, help).
"""

from __future__ import annotations

import math

import numpy as np

from twin.errors import TwinError
from twin.render.components import Ghost, Hidden, ShadeMode
from twin.render.gui.state import ViewerState
from twin.scene import Light, LightKind


class ViewActions(ViewerState):
    """What the camera, the lights, the materials and the render settings show."""

    def sync_camera(self) -> None:
        self.orbit.apply(self.camera)

    def set_camera(self, eye=None, target=None, up=None) -> None:
        if target is not None:
            self.orbit.target = np.asarray(target, float)
        if eye is not None:
            self.orbit.set_eye(eye)
        self.orbit.apply(self.camera)
        if up is not None:
            self.camera.up = np.asarray(up, float)

    def frame_arm(self) -> None:
        if self.framing is not None:
            lo, hi = self.framing
            self.orbit.yaw, self.orbit.pitch = math.radians(45.0), math.radians(20.0)
            self.orbit.frame(lo, hi, self.camera.fovy, self.camera.aspect)
        self.orbit.apply(self.camera)

    def set_light(self, position=None, color=None, intensity=None) -> None:
        light = self.light(LightKind.POINT)
        if light is None:
            light = Light()
            self.world.add(self.world.create_entity("light"), light)
        if position is not None:
            light.position = np.asarray(position, float)
        if color is not None:
            light.color = np.asarray(color, float)
        if intensity is not None:
            light.intensity = float(intensity)

    def set_material(self, name: str, color=None, shininess=None) -> None:
        """Recolour (RGB or RGBA, 0..1) or change the Phong exponent of a material."""
        if name not in self.materials:
            known = ", ".join(self.materials) or "none"
            raise TwinError(f"unknown material {name!r}; materials: {known}")
        for mat in self.materials[name]:
            if color is not None:
                c = np.asarray(color, float)
                base = np.asarray(mat.base_color, float).copy()
                base[: len(c)] = c
                mat.base_color = base
            if shininess is not None:
                mat.shininess = float(shininess)

    def toggle_texture(self) -> None:
        self.settings.textures = not self.settings.textures

    def toggle_wireframe(self) -> None:
        self.settings.wireframe = not self.settings.wireframe

    def toggle_weights(self) -> None:
        s = self.settings
        s.shade_mode = (
            ShadeMode.MATERIAL if s.shade_mode == ShadeMode.WEIGHTS else ShadeMode.WEIGHTS
        )

    def toggle_ghosts(self) -> None:
        for e, _ in list(self.world.query(Ghost)):
            if self.world.has(e, Hidden):
                self.world.remove(e, Hidden)
            else:
                self.world.add(e, Hidden())

    def toggle_help(self) -> None:
        self.show_help = not self.show_help
