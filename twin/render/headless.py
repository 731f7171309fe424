"""Rendering without a display: the Python API behind `twin render` (and the demo).

from twin.render.headless import HeadlessRenderer, default_scene
scene = default_scene()                    # bundled arm, default clip, camera, lights
with HeadlessRenderer((640, 480)) as hr:
    rgba = hr.render(scene.world)          # (480, 640, 4) uint8, top row first
    hr.image(scene.world).save("arm.png")
    for frame in hr.frames(scene, times): ...
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.animation import AnimationPlayer
from twin.ecs import World
from twin.render.camera import OrbitCamera
from twin.render.components import RenderSettings
from twin.render.context import create_headless_context, release_headless_context
from twin.render.renderer import Renderer
from twin.render.scene import SceneIndex, scene_bounds
from twin.render.system import RenderSystem
from twin.scene import AnimationSystem, Camera, TransformSystem


@dataclass
class Scene:
    """A World with one model: its root (Rig) entity, the model, and the clip file
    (built by twin.app.build_scene)."""

    world: World
    rig: int
    model: object
    clip_path: Path | None = None
    camera: int | None = None
    hardware: object | None = None  # what twin.app's hardware hook attached, if any
    framing: tuple | None = None  # (lo, hi) world box of the model over its clip

    @property
    def materials(self) -> list:
        """The Material components of this model's mesh entities (what the renderer
        draws with; spawn_model gives each mesh entity its own copy)."""
        from twin.assets import Material, MeshRef

        w = self.world
        return [w.get(e, Material) for e, ref in w.query(MeshRef) if int(ref.rig) == int(self.rig)]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return scene_bounds(self.world)


def default_scene(model=None, clip=None, *, animate: bool = True) -> Scene:
    """The scene twin.app.build_scene makes (kept for the API's users)."""
    from twin.app import build_scene

    return build_scene(model, clip, animate=animate)


def frame_camera(
    cam: Camera, lo, hi, yaw_deg: float = 45.0, pitch_deg: float = 20.0, aspect: float = 4 / 3
) -> OrbitCamera:
    """Aim a Camera at the box [lo, hi] from yaw / pitch, far enough to fit it."""
    orbit = OrbitCamera(yaw=np.radians(yaw_deg), pitch=np.radians(pitch_deg))
    orbit.frame(lo, hi, cam.fovy, aspect)
    orbit.apply(cam)
    return orbit


class HeadlessRenderer:
    """A Renderer on its own EGL context and offscreen framebuffer."""

    def __init__(
        self, size=(640, 480), samples: int = 4, settings: RenderSettings | None = None, ctx=None
    ):
        self._own_ctx = ctx is None
        self.ctx = ctx or create_headless_context()
        self.renderer = Renderer(self.ctx, size=size, samples=samples, settings=settings)
        self.system = RenderSystem(self.renderer)
        self._released = False

    @property
    def settings(self) -> RenderSettings:
        return self.renderer.settings

    @property
    def size(self) -> tuple[int, int]:
        return self.renderer.size

    @property
    def index(self) -> SceneIndex:
        return self.system.index

    def resize(self, size) -> None:
        """Change the image size (width, height); the context is made current for it."""
        with self.ctx:
            self.renderer.resize(size)

    def render(self, world: World) -> np.ndarray:
        """Draw the World as it is now; (H, W, 4) uint8 RGBA, top row first."""
        with self.ctx:  # current for this frame, whatever else (a window) is current
            self.system.update(world, 0.0)
            return self.renderer.read()

    def image(self, world: World):
        from PIL import Image

        return Image.fromarray(self.render(world))

    render_to_image = image

    def frames(self, scene: Scene, times: Iterable[float]) -> Iterator[np.ndarray]:
        """One image per clip time: the scene's player is paused at t (every other one
        at t plus its phase against it), then the animation and transform systems run,
        then the frame is drawn."""
        world = scene.world
        anim, transforms = AnimationSystem(), TransformSystem()
        # the other players keep their phase against the scene's own (a fleet's arms)
        lead = world.try_get(scene.rig, AnimationPlayer)
        base = lead.playhead if lead is not None else 0.0
        players = [(p, p.playhead - base) for _, p in world.query(AnimationPlayer)]
        for t in times:
            for player, phase in players:
                player.pause()
                player.seek(float(t) + phase)
            anim.update(world, 0.0)
            transforms.update(world, 0.0)
            yield self.render(world)

    def release(self) -> None:
        if self._released:
            return
        self._released = True
        with self.ctx:
            self.renderer.release()
        if self._own_ctx:
            release_headless_context(self.ctx)

    def __enter__(self) -> HeadlessRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def render_image(world: World, size=(640, 480), samples: int = 4, settings=None) -> np.ndarray:
    """One frame of world on a fresh headless context."""
    with HeadlessRenderer(size, samples, settings) as hr:
        return hr.render(world)


def render_frames(
    scene: Scene, times, size=(640, 480), samples: int = 4, settings=None
) -> Iterator[np.ndarray]:
    """Frames of scene at the given clip times, on a fresh headless context."""
    with HeadlessRenderer(size, samples, settings) as hr:
        yield from hr.frames(scene, times)
