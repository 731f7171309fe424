"""Finding libassimp and importing pyassimp against exactly that library.

pyassimp ships no library and looks for one only in a few system folders. The
``cmeel-assimp`` wheel (a project dependency, so ``pip install`` alone is enough)
puts ``libassimp.so`` under ``site-packages/cmeel.prefix/lib``, which pyassimp
does not search. Here the library is chosen in this order:

1. the file named by the environment variable ``TWIN_LIBASSIMP``;
2. the cmeel-assimp wheel's library;
3. a system libassimp (``apt install libassimp5``, Homebrew, ...).

pyassimp is then imported with its search restricted to that library's folder
(or, when it was imported already, re-bound to that library), its struct layout
is corrected (:mod:`twin.assets.assimp.layout`), and a tiny skinned, animated model
is imported from memory as a self-test of the layout. A loaded shared library is
process-wide by nature, so the result is kept for the process (``assimp()``).
With no usable library a ModelError says how to get one."""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from twin.assets.assimp import layout
from twin.assets.assimp.selftest import check_layout
from twin.errors import ModelError

ENV_VAR = "TWIN_LIBASSIMP"
MIN_VERSION = (5, 1)
HOW_TO_GET = (
    "install one with `pip install cmeel-assimp` (the project's pip-only path) or "
    "`apt install libassimp5` (Debian/Ubuntu), or name the library file in the "
    f"environment variable {ENV_VAR}"
)
_LIB_NAMES = ("libassimp.so", "libassimp.dylib", "assimp.dll")
_SYSTEM_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
    "/opt/homebrew/lib",
)


@dataclass(frozen=True)
class Assimp:
    """The loaded library: pyassimp's modules bound to it, and where it came from."""

    path: Path
    origin: str  # 'env' | 'cmeel' | 'system'
    version: tuple[int, int, int]
    pyassimp: ModuleType  # the pyassimp package
    core: ModuleType
    structs: ModuleType
    postprocess: ModuleType
    dll: ctypes.CDLL

    def import_file(self, path: str, flags: int):
        """aiImportFile: the aiScene* (NULL pointer on failure, see last_error)."""
        return self.core._assimp_lib.load(os.fsencode(path), flags)

    def import_memory(self, data: bytes, flags: int, hint: str):
        return self.core._assimp_lib.load_mem(data, len(data), flags, hint.encode("ascii"))

    def release(self, scene_ptr) -> None:
        self.core._assimp_lib.release(scene_ptr)

    def last_error(self) -> str:
        return (self.dll.aiGetErrorString() or b"").decode("utf-8", "replace").strip()


def _is_lib(name: str) -> bool:
    low = name.lower()
    return any(low == n or low.startswith(n + ".") for n in _LIB_NAMES) or (
        low.startswith("libassimp") and ".so." in low
    )


def _cmeel_dirs() -> list[Path]:
    dirs: list[Path] = []
    try:
        from importlib.metadata import PackageNotFoundError, distribution

        dist = distribution("cmeel-assimp")
        for f in dist.files or ():
            if _is_lib(Path(str(f)).name):
                dirs.append(Path(str(dist.locate_file(f))).parent)
    except (ImportError, PackageNotFoundError):
        pass
    for entry in sys.path:
        d = Path(entry or ".") / "cmeel.prefix" / "lib"
        if d.is_dir():
            dirs.append(d)
    return list(dict.fromkeys(d.resolve() for d in dirs if d.is_dir()))


def _libs_in(folder: Path) -> list[Path]:
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return []
    return [folder / n for n in names if _is_lib(n)]


def candidates() -> list[tuple[Path, str]]:
    """Library files to try, in order of preference, with their origin."""
    out: list[tuple[Path, str]] = []
    env = os.environ.get(ENV_VAR)
    if env:
        out.append((Path(env), "env"))
    for d in _cmeel_dirs():
        out.extend((p, "cmeel") for p in _libs_in(d))
    for system_dir in _SYSTEM_DIRS:
        out.extend((p, "system") for p in _libs_in(Path(system_dir)))
    found = ctypes.util.find_library("assimp")
    if found:
        out.append((Path(found), "system"))
    return list(dict.fromkeys(out))


def _version(dll) -> tuple[int, int, int]:
    parts = []
    for fn in ("aiGetVersionMajor", "aiGetVersionMinor", "aiGetVersionPatch"):
        f = getattr(dll, fn, None)
        if f is None:
            parts.append(0)
            continue
        f.restype = ctypes.c_uint
        parts.append(int(f()))
    return tuple(parts)  # type: ignore[return-value]


def find_library(
    search: list[tuple[Path, str]] | None = None,
) -> tuple[Path, str, ctypes.CDLL, tuple[int, int, int]]:
    """The first of search (default: candidates()) that loads and exports
    aiImportFile, or ModelError saying how to get a library."""
    tried: list[str] = []
    for path, origin in candidates() if search is None else search:
        try:
            dll = ctypes.CDLL(str(path))
            dll.aiImportFile  # noqa: B018 - raises AttributeError when missing
        except (OSError, AttributeError) as exc:
            if origin == "env":
                raise ModelError(f"{ENV_VAR}={path}: not a loadable libassimp ({exc})") from None
            tried.append(f"{path} ({exc})")
            continue
        dll.aiGetErrorString.restype = ctypes.c_char_p
        return path, origin, dll, _version(dll)
    detail = f" (tried: {'; '.join(tried)})" if tried else ""
    raise ModelError(f"libassimp not found{detail}; {HOW_TO_GET}")


def _import_pyassimp(lib_dir: Path):
    """Import pyassimp so that its own library search sees only lib_dir."""
    if "pyassimp.core" in sys.modules:
        import pyassimp

        return pyassimp
    spec = importlib.util.find_spec("pyassimp")
    if spec is None or spec.loader is None:
        raise ModelError("pyassimp is not installed: pip install pyassimp==5.2.5")
    package = importlib.util.module_from_spec(spec)
    sys.modules["pyassimp"] = package
    try:
        import pyassimp.helper as helper

        helper.additional_dirs[:] = [str(lib_dir)]
        spec.loader.exec_module(package)  # runs `from .core import *`
    except Exception as exc:
        for name in [m for m in sys.modules if m == "pyassimp" or m.startswith("pyassimp.")]:
            del sys.modules[name]
        raise ModelError(f"pyassimp could not be imported with {lib_dir}: {exc}") from None
    return package


_loaded: list[Assimp] = []


def assimp() -> Assimp:
    """The process's libassimp + corrected pyassimp (loaded on first call)."""
    if _loaded:
        return _loaded[0]
    path, origin, _, version = find_library()
    if version[:2] < MIN_VERSION:
        raise ModelError(
            f"{path} is libassimp {'.'.join(map(str, version))}; twin needs "
            f"{'.'.join(map(str, MIN_VERSION))} or newer (older struct layout); {HOW_TO_GET}"
        )
    pyassimp = _import_pyassimp(path.parent)
    import pyassimp.core as core
    import pyassimp.helper as helper
    import pyassimp.postprocess as postprocess
    import pyassimp.structs as structs

    # bind exactly the chosen file, whatever pyassimp's own search picked
    bound = helper.try_load_functions(str(path), ctypes.CDLL(str(path)))
    if bound is None:
        raise ModelError(f"{path}: not a usable libassimp (missing import/export functions)")
    lib_cls = type(core._assimp_lib)
    (
        lib_cls.load,
        lib_cls.load_mem,
        lib_cls.export,
        lib_cls.export_blob,
        lib_cls.release,
        lib_cls.dll,
    ) = bound[1:]
    lib_cls.dll.aiGetErrorString.restype = ctypes.c_char_p

    layout.apply(structs, core._assimp_lib)
    lib = Assimp(path, origin, version, pyassimp, core, structs, postprocess, lib_cls.dll)
    check_layout(lib)
    _loaded.append(lib)
    return lib
