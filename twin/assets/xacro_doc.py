"""Expand a .xacro description to URDF text with the `xacro` package (macros,
properties, includes, ``${}`` maths, ``$(arg)``), no ROS install needed.

``$(find NAME)`` is answered by the same PackageResolver that resolves
``package://`` URIs (xacro itself asks ament_index, which needs ROS). xacro keeps
its state in module globals, so expansions are serialised by a lock. A broken
file raises ModelError naming the file being processed (the included one where
the problem is there) and the macro being expanded."""

from __future__ import annotations

import contextlib
import io
import threading
from pathlib import Path

from twin.assets.packages import PackageResolver
from twin.errors import ModelError

_LOCK = threading.Lock()


def is_xacro(path: Path) -> bool:
    return Path(path).name.lower().endswith(".xacro")


def expand(path: Path, resolver: PackageResolver, args: dict[str, str] | None = None) -> str:
    """The URDF text of the xacro file at path (args: its ``$(arg NAME)`` values)."""
    try:
        import xacro
        from xacro import substitution_args
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ModelError(f"{path}: reading .xacro needs the 'xacro' package ({exc})") from None
    path = Path(path)
    with _LOCK:
        saved_find = substitution_args._eval_find
        substitution_args._eval_find = lambda name: str(resolver.package(name))
        noise = io.StringIO()
        try:
            with contextlib.redirect_stderr(noise):
                doc = xacro.process_file(str(path), mappings=dict(args or {}))
            return doc.toxml()
        except ModelError:
            raise
        except Exception as exc:  # xacro raises XacroException, XML and eval errors
            raise ModelError(_describe(path, exc, xacro)) from None
        finally:
            substitution_args._eval_find = saved_find


def _describe(path: Path, exc: Exception, xacro) -> str:
    files = [f for f in (getattr(xacro, "filestack", None) or []) if f]
    where = str(files[-1]) if files else str(path)
    if files and Path(files[-1]).resolve() != path.resolve():
        where += f" (included from {path})"
    macros = getattr(xacro, "macrostack", None) or []
    names = [m.body.getAttribute("name") for m in macros if getattr(m, "body", None)]
    inside = f" in macro {names[-1]!r}" if names else ""
    text = str(exc).strip() or type(exc).__name__
    inner = getattr(exc, "exc", None)  # a ModelError raised inside $(find) comes wrapped
    if isinstance(inner, ModelError):
        return str(inner)
    return f"{where}: xacro{inside}: {text}"
