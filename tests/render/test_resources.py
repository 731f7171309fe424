"""GL resource handling: a Renderer releases every GL object it made, a headless
renderer can be made and released repeatedly in one process, and resized outside
its context."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from twin.app import build_scene
from twin.errors import RenderError
from twin.render.headless import HeadlessRenderer


@pytest.fixture(scope="module")
def scene():
    return build_scene()


def _gl_objects(renderer) -> list:
    """Every moderngl object the renderer holds (attributes, dict values, attachments)."""
    found = []

    def visit(v):
        if isinstance(v, dict):
            for x in v.values():
                visit(x)
        elif isinstance(v, tuple | list):
            for x in v:
                visit(x)
        elif hasattr(v, "mglo") and not isinstance(v, moderngl.Context):
            found.append(v)
            if isinstance(v, moderngl.Framebuffer):
                for att in (*v.color_attachments, v.depth_attachment):
                    if att is not None:
                        found.append(att)
        elif hasattr(v, "vaos") and hasattr(v, "buffers"):  # a GpuMesh
            visit(v.vaos)
            visit(v.buffers)
            visit(v.index_buffer)

    for value in vars(renderer).values():
        visit(value)
    return found


def _released(obj) -> bool:
    return type(obj.mglo).__name__ == "InvalidObject"


def test_release_frees_every_gl_object(scene):
    with HeadlessRenderer((64, 48), samples=4) as hr:
        hr.render(scene.world)
        objects = _gl_objects(hr.renderer)
        kinds = {type(o).__name__ for o in objects}
        assert {"Program", "Texture", "Buffer", "VertexArray", "Framebuffer"} <= kinds
        with hr.ctx:
            hr.renderer.release()
        alive = [o for o in objects if not _released(o)]
        assert not alive, (
            f"{len(alive)} GL objects left: {sorted({type(o).__name__ for o in alive})}"
        )


def test_headless_renderer_twice_in_one_process(scene):
    images = []
    for _ in range(2):
        with HeadlessRenderer((64, 48), samples=0) as hr:
            images.append(hr.render(scene.world))
    np.testing.assert_array_equal(images[0], images[1])
    assert images[0].std() > 5  # something was drawn


def test_resize_outside_the_context(scene):
    with HeadlessRenderer((64, 48), samples=4) as hr:
        small = hr.render(scene.world)
        hr.resize((96, 72))  # no `with hr.ctx:` needed
        assert hr.size == (96, 72)
        big = hr.render(scene.world)
        assert small.shape == (48, 64, 4) and big.shape == (72, 96, 4)
        assert big.std() > 5
        with pytest.raises(RenderError, match="16"):
            hr.resize((0, 10))
