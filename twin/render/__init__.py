"""Rendering: moderngl GPU skinning + Phong lighting, a RenderSystem for the ECS, an orbit
camera, a pyglet window with a Dear ImGui GUI (`twin view`) and headless EGL rendering
(`twin render`). Only this package touches OpenGL.

Main entry points (imported lazily, so `import twin.render` needs no GL):
  twin.render.headless.HeadlessRenderer(size).render(world) -> (H, W, 4) uint8
  twin.app.build_scene(model=None, clip=None) -> twin.scene.scene.Scene
  twin.render.renderer.Renderer(ctx, size)  (draw / read / skin_readback)
  twin.render.system.RenderSystem(renderer)
  twin.render.window.Viewer(world, rig)      (step / screenshot / run)
  twin.render.components: Ghost, Hidden, RenderSettings
"""

from twin.render.components import Ghost, Hidden, RenderSettings

__all__ = ["Ghost", "Hidden", "RenderSettings"]
