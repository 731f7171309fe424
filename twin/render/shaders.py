"""GLSL sources from the project's shaders/ folder, with ``#include`` and errors that
name the file and line.

A source may contain ``#include "other.glsl"`` lines (after ``#version``); the loader
inlines them and keeps a map from every line of the combined text back to its file
and line, so a compiler message such as Mesa's ``0:12(5): error: ...`` or NVIDIA's
``0(12) : error ...`` becomes ``shaders/skinning.glsl:3: error: ...``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from twin.errors import RenderError
from twin.paths import data_path

SHADER_DIR = data_path("shaders")

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
# Mesa: "0:12(5): error", NVIDIA: "0(12) : error", some drivers: "ERROR: 0:12: ..."
_LINE_PATTERNS = (
    re.compile(r"\b(\d+):(\d+)\((\d+)\)"),
    re.compile(r"\b(\d+)\((\d+)\)\s*:"),
    re.compile(r"ERROR:\s*(\d+):(\d+):"),
)


@dataclass
class ShaderSource:
    """Combined GLSL text and, per line (0-based), the (file, 1-based line) it came from."""

    path: Path
    text: str
    origins: list[tuple[Path, int]]

    def origin(self, line: int) -> tuple[Path, int]:
        """File and line of 1-based line ``line`` of the combined text."""
        if 1 <= line <= len(self.origins):
            return self.origins[line - 1]
        return self.path, line


def shader_path(name: str | Path, directory: Path | None = None) -> Path:
    path = Path(name)
    if not path.is_absolute():
        path = (directory or SHADER_DIR) / path
    return path


def _display(path: Path) -> str:
    try:
        return str(path.relative_to(SHADER_DIR.parent))
    except ValueError:
        return str(path)


def load_source(name: str | Path, directory: Path | None = None) -> ShaderSource:
    """Read a shader file and inline its includes (relative to the including file)."""
    path = shader_path(name, directory)
    lines: list[str] = []
    origins: list[tuple[Path, int]] = []

    def visit(p: Path, stack: tuple[Path, ...], where: str) -> None:
        if p in stack:
            chain = " -> ".join(_display(s) for s in (*stack, p))
            raise RenderError(f"{where}: shader include cycle: {chain}")
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise RenderError(
                f"{where}: shader file {_display(p)} not found (shader folder: {SHADER_DIR})"
            ) from None
        except OSError as exc:
            raise RenderError(f"{where}: cannot read shader {_display(p)}: {exc}") from None
        for number, line in enumerate(text.splitlines(), start=1):
            m = _INCLUDE.match(line)
            if m:
                visit(p.parent / m.group(1), (*stack, p), f"{_display(p)}:{number}")
            else:
                lines.append(line)
                origins.append((p, number))

    visit(path, (), _display(path))
    return ShaderSource(path, "\n".join(lines) + "\n", origins)


def translate_log(log: str, source: ShaderSource) -> str:
    """Rewrite a compiler log's line references into file:line of the original files."""
    out = []
    for raw in log.splitlines():
        line = raw.strip()
        if not line or set(line) <= {"="} or line in ("GLSL Compiler failed",):
            continue
        for pattern in _LINE_PATTERNS:
            m = pattern.search(line)
            if m:
                number = int(m.group(2))
                path, original = source.origin(number)
                message = line[m.end() :].lstrip(" :")
                line = f"{_display(path)}:{original}: {message}"
                break
        out.append(line)
    return "\n".join(out)


_STAGES = {
    "vertex_shader": "vertex",
    "fragment_shader": "fragment",
    "geometry_shader": "geometry",
}


def build_program(ctx, vertex: str, fragment: str | None = None, *, varyings=(), directory=None):
    """Compile and link a moderngl program from shader files.

    ``varyings`` names the vertex outputs captured by transform feedback (then no
    fragment shader is needed). Raises RenderError naming the file and line."""
    import moderngl

    sources = {"vertex_shader": load_source(vertex, directory)}
    if fragment is not None:
        sources["fragment_shader"] = load_source(fragment, directory)
    kwargs: dict[str, str | list[str]] = {k: s.text for k, s in sources.items()}
    if varyings:
        kwargs["varyings"] = list(varyings)
    try:
        return ctx.program(**kwargs)
    except moderngl.Error as exc:
        message = str(exc)
        names = " + ".join(_display(s.path) for s in sources.values())
        if "Compiler failed" in message:
            # moderngl names the failing stage on its own line ("vertex_shader")
            stage = next((k for k in _STAGES if k in message), "vertex_shader")
            source = sources.get(stage, sources["vertex_shader"])
            detail = translate_log(message.replace(stage, ""), source)
            raise RenderError(
                f"{_STAGES[stage]} shader {_display(source.path)} failed to compile:\n{detail}"
            ) from None
        detail = "\n".join(
            ln.strip() for ln in message.splitlines() if ln.strip() and set(ln.strip()) != {"="}
        )
        raise RenderError(f"shader program {names} failed to link:\n{detail}") from None
