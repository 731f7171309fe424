"""Shader files: includes, and compile / link errors that name the file and line."""

from __future__ import annotations

import pytest

from twin.errors import RenderError
from twin.render.shaders import SHADER_DIR, build_program, load_source, translate_log


def _write(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return tmp_path / name


def test_include_inlines_and_maps_lines(tmp_path):
    _write(tmp_path, "lib.glsl", "// lib line 1\nfloat f() { return 1.0; }\n")
    _write(tmp_path, "main.vert", '#version 330 core\n#include "lib.glsl"\nvoid main() {}\n')
    src = load_source("main.vert", tmp_path)
    assert src.text.splitlines() == [
        "#version 330 core",
        "// lib line 1",
        "float f() { return 1.0; }",
        "void main() {}",
    ]
    assert src.origin(3) == (tmp_path / "lib.glsl", 2)
    assert src.origin(4) == (tmp_path / "main.vert", 3)


def test_include_cycle_and_missing_file_are_errors(tmp_path):
    _write(tmp_path, "a.glsl", '#include "b.glsl"\n')
    _write(tmp_path, "b.glsl", '#include "a.glsl"\n')
    with pytest.raises(RenderError, match="include cycle"):
        load_source("a.glsl", tmp_path)
    _write(tmp_path, "c.vert", '#version 330 core\n#include "nope.glsl"\n')
    with pytest.raises(RenderError, match=r"c.vert:2: shader file .*nope.glsl not found"):
        load_source("c.vert", tmp_path)


def test_translate_log_understands_mesa_and_nvidia(tmp_path):
    _write(tmp_path, "inc.glsl", "x\ny\n")
    _write(tmp_path, "m.vert", '#version 330 core\n#include "inc.glsl"\nz\n')
    src = load_source("m.vert", tmp_path)
    mesa = translate_log("0:3(5): error: syntax error", src)
    nvidia = translate_log("0(4) : error C0000: syntax error", src)
    assert mesa.endswith("inc.glsl:2: error: syntax error")
    assert nvidia.endswith("m.vert:3: error C0000: syntax error")


FRAG = "#version 330 core\nout vec4 c;\nvoid main() { c = vec4(1.0); }\n"


def test_compile_error_names_file_and_line(gl_ctx, tmp_path):
    _write(tmp_path, "f.frag", FRAG)
    _write(tmp_path, "helper.glsl", "vec4 helper() {\n    return vec4(1.0)\n}\n")
    _write(
        tmp_path,
        "bad.vert",
        '#version 330 core\n#include "helper.glsl"\nvoid main() { gl_Position = helper(); }\n',
    )
    with pytest.raises(RenderError) as err:
        build_program(gl_ctx, "bad.vert", "f.frag", directory=tmp_path)
    msg = str(err.value)
    # the missing ';' is on line 2 of helper.glsl; Mesa reports it at the next token (line 3)
    assert "vertex shader" in msg and "bad.vert" in msg
    assert "helper.glsl:2:" in msg or "helper.glsl:3:" in msg, msg


def test_fragment_error_and_link_error(gl_ctx, tmp_path):
    _write(
        tmp_path,
        "ok.vert",
        "#version 330 core\nout vec3 q;\nvoid main() { q = vec3(0.0); gl_Position = vec4(0.0); }\n",
    )
    _write(tmp_path, "bad.frag", "#version 330 core\nout vec4 c;\n\nvoid main() { c = nope; }\n")
    with pytest.raises(RenderError, match=r"fragment shader .*bad.frag.*\n.*bad.frag:4:"):
        build_program(gl_ctx, "ok.vert", "bad.frag", directory=tmp_path)
    _write(
        tmp_path,
        "mismatch.frag",
        "#version 330 core\nin vec2 q;\nout vec4 c;\nvoid main() { c = vec4(q, 0, 1); }\n",
    )
    with pytest.raises(RenderError, match=r"ok.vert \+ .*mismatch.frag failed to link"):
        build_program(gl_ctx, "ok.vert", "mismatch.frag", directory=tmp_path)


def test_project_shaders_all_build(gl_ctx):
    names = sorted(p.name for p in SHADER_DIR.iterdir())
    assert {"skinned.vert", "phong.frag", "skinning.glsl", "skin_feedback.vert"} <= set(names)
    build_program(gl_ctx, "skinned.vert", "phong.frag")
    build_program(gl_ctx, "skin_feedback.vert", varyings=("outPosition", "outNormal"))
    for pair in (
        ("sky.vert", "sky.frag"),
        ("floor.vert", "floor.frag"),
        ("marker.vert", "marker.frag"),
        ("imgui.vert", "imgui.frag"),
    ):
        build_program(gl_ctx, *pair)
