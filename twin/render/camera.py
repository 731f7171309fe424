"""Orbit camera: yaw / pitch / distance about a target, Y up. Writes a Camera component."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PITCH_LIMIT = np.radians(89.0)


@dataclass
class OrbitCamera:
    """Eye = target + distance × (cos p sin y, sin p, cos p cos y) (yaw about +Y, from +Z)."""

    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.18, 0.0]))
    distance: float = 0.85
    yaw: float = np.radians(45.0)
    pitch: float = np.radians(20.0)
    min_distance: float = 0.02
    max_distance: float = 50.0

    @property
    def eye(self) -> np.ndarray:
        cp = np.cos(self.pitch)
        offset = np.array([cp * np.sin(self.yaw), np.sin(self.pitch), cp * np.cos(self.yaw)])
        return np.asarray(self.target, float) + self.distance * offset

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward) unit vectors of the view."""
        forward = np.asarray(self.target, float) - self.eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    def orbit(self, dyaw: float, dpitch: float) -> None:
        """Turn about the target by angles in radians (mouse drag: pixels × 0.01)."""
        self.yaw = float((self.yaw + dyaw) % (2 * np.pi))
        self.pitch = float(np.clip(self.pitch + dpitch, -PITCH_LIMIT, PITCH_LIMIT))

    def pan(self, dx: float, dy: float, fovy: float, viewport_height: float) -> None:
        """Move target and eye in the view plane by a drag of (dx, dy) pixels, so the
        point under the mouse stays under it."""
        right, up, _ = self.basis()
        metres_per_pixel = 2.0 * self.distance * np.tan(fovy / 2.0) / max(viewport_height, 1.0)
        self.target = np.asarray(self.target, float) - (right * dx + up * dy) * metres_per_pixel

    def zoom(self, steps: float) -> None:
        """Scroll steps: positive moves closer (each step × 0.9)."""
        d = self.distance * (0.9 ** float(steps))
        self.distance = float(np.clip(d, self.min_distance, self.max_distance))

    def frame(self, lo, hi, fovy: float, aspect: float = 1.0, margin: float = 1.15) -> None:
        """Aim at the centre of the box [lo, hi] and back off, along the current yaw and
        pitch, until all eight of its corners are inside the view (with margin)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        self.target = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        self.distance = 1.0
        right, up, forward = self.basis()
        corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
        q = lo + corners * (hi - lo) - self.target
        tan_y = np.tan(fovy / 2.0)
        tan_x = tan_y * aspect
        depth = q @ forward  # how far behind the target (along the view) each corner is
        need = np.maximum(
            margin * np.abs(q @ right) / tan_x - depth, margin * np.abs(q @ up) / tan_y - depth
        )
        self.min_distance = min(self.min_distance, 0.02 * radius)
        fit = max(float(need.max()), 1.05 * radius)  # never inside the box
        self.distance = float(np.clip(fit, self.min_distance, 1e9))
        self.max_distance = max(self.max_distance, self.distance * 10)

    def set_eye(self, eye) -> None:
        """Keep the target, put the eye at a point (yaw, pitch, distance from it)."""
        offset = np.asarray(eye, float) - np.asarray(self.target, float)
        d = float(np.linalg.norm(offset))
        if d < 1e-9:
            return
        self.distance = d
        self.pitch = float(np.clip(np.arcsin(offset[1] / d), -PITCH_LIMIT, PITCH_LIMIT))
        self.yaw = float(np.arctan2(offset[0], offset[2]) % (2 * np.pi))

    @classmethod
    def from_camera(cls, camera) -> OrbitCamera:
        orbit = cls(target=np.array(camera.target, float))
        orbit.set_eye(camera.eye)
        # zoom limits relative to where the camera is (a centimetre model sits far away)
        orbit.max_distance = max(orbit.max_distance, 10.0 * orbit.distance)
        orbit.min_distance = min(orbit.min_distance, 0.02 * orbit.distance)
        return orbit

    def apply(self, camera) -> None:
        """Write eye / target / up into a Camera component."""
        camera.eye = self.eye
        camera.target = np.array(self.target, float)
        camera.up = np.array([0.0, 1.0, 0.0])


def clip_planes(camera, lo, hi) -> None:
    """Near and far planes of a Camera for the box [lo, hi] (the model over its clip):
    near 1/25 of the box's radius, far past the box from 10× the camera's distance
    (the viewer's zoom-out limit), and at least 200 radii. A 0.3 m arm keeps the
    defaults 0.01 and 50 m; a model in centimetres or millimetres gets planes of its
    own size instead of vanishing behind the far plane."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)
    distance = float(np.linalg.norm(np.asarray(camera.eye, float) - (lo + hi) / 2.0))
    camera.near = 0.04 * radius
    camera.far = max(200.0 * radius, 10.0 * distance + 2.0 * radius)


def frame_camera(
    cam, lo, hi, yaw_deg: float = 45.0, pitch_deg: float = 20.0, aspect: float = 4 / 3
) -> OrbitCamera:
    """Aim a Camera at the box [lo, hi] from yaw / pitch, far enough to fit it."""
    orbit = OrbitCamera(yaw=np.radians(yaw_deg), pitch=np.radians(pitch_deg))
    orbit.frame(lo, hi, cam.fovy, aspect)
    orbit.apply(cam)
    return orbit
