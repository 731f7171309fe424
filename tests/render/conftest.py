"""Fixtures for the renderer's tests: one headless GL context per module and the
synthetic tube rig."""

from __future__ import annotations

import numpy as np
import pytest

from tests.render.kit import tube_mesh, tube_skeleton
from twin.assets.model import Material
from twin.errors import RenderError


@pytest.fixture(scope="module")
def gl_ctx():
    from twin.render.context import create_headless_context, release_headless_context

    try:
        ctx = create_headless_context()
    except RenderError as exc:
        pytest.skip(f"no headless OpenGL here: {exc}")
    yield ctx
    release_headless_context(ctx)


@pytest.fixture(scope="module")
def tube():
    return tube_skeleton(), tube_mesh(), Material("tube", np.array([0.8, 0.35, 0.2, 1.0]), 32.0)
