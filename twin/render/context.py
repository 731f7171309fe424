"""OpenGL contexts: headless (EGL, no display needed) and the current window's."""

from __future__ import annotations

from twin.errors import RenderError

REQUIRED_GL = 330

INSTALL_HINT = (
    "install an OpenGL driver with EGL: on Debian/Ubuntu `apt-get install libegl1 "
    "libgl1-mesa-dri libgles2` (Mesa; llvmpipe renders on the CPU where there is no GPU), "
    "on Fedora `dnf install mesa-libEGL mesa-dri-drivers`"
)


def _check_version(ctx, where: str):
    if ctx.version_code < REQUIRED_GL:
        version = ctx.info.get("GL_VERSION", ctx.version_code)
        ctx.release()
        raise RenderError(
            f"{where} gives OpenGL {version}; twin needs OpenGL 3.3 core or newer ({INSTALL_HINT})"
        )
    return ctx


def create_headless_context(backend: str = "egl"):
    """A standalone moderngl context without a window (EGL by default).

    Raises RenderError saying what to install when no OpenGL is available."""
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - moderngl is a dependency
        raise RenderError(f"moderngl is not installed ({exc}); `pip install moderngl`") from None
    try:
        # moderngl's stub types **settings as Dict values; they are plain keyword values
        ctx = moderngl.create_standalone_context(
            require=REQUIRED_GL,
            backend=backend,  # type: ignore[arg-type]
        )
    except Exception as exc:
        raise RenderError(
            f"no headless OpenGL context ({backend} backend): {exc}. To fix it, {INSTALL_HINT}"
        ) from None
    return _check_version(ctx, f"the headless {backend} context")


def _release_current_egl() -> None:
    """Make no EGL context current on this thread.

    A released moderngl standalone (EGL) context stays current; a window's GLX context
    made current afterwards then shares the thread's GL dispatch with it, and draws go
    to the EGL context's incomplete framebuffer. Best effort: no EGL, nothing to do."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError:
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglGetCurrentContext.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    egl.eglMakeCurrent.restype = ctypes.c_uint
    display = egl.eglGetCurrentDisplay()
    if display and egl.eglGetCurrentContext():
        egl.eglMakeCurrent(display, None, None, None)


def before_window() -> None:
    """Call before creating a window: no headless context may stay current."""
    _release_current_egl()


def release_headless_context(ctx) -> None:
    """Release a standalone context and leave no EGL context current."""
    ctx.release()
    _release_current_egl()


def create_window_context():
    """The moderngl context of the current (window) OpenGL context."""
    import moderngl

    try:
        # moderngl.create_context() hands back a cached default context, which may be
        # another (e.g. headless) context of this process: wrap the current one afresh
        moderngl.init_context()
        ctx = moderngl.get_context()
    except Exception as exc:
        raise RenderError(
            f"cannot use the window's OpenGL context: {exc}. {INSTALL_HINT}"
        ) from None
    return _check_version(ctx, "the window's OpenGL context")


def describe(ctx) -> str:
    info = ctx.info
    return f"{info.get('GL_RENDERER', '?')}, OpenGL {info.get('GL_VERSION', ctx.version_code)}"
