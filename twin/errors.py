"""Errors a user can cause. The CLI prints these without a traceback."""


class TwinError(Exception):
    """Base of every error whose message a user can act on."""


class ConfigError(TwinError):
    """A user-edited file (config, clip) is missing, malformed or invalid."""


class ModelError(TwinError):
    """A model file cannot be imported."""


class HardwareError(TwinError):
    """The servo bus or a servo failed."""


class RenderError(TwinError):
    """OpenGL is unavailable or a shader failed to build."""
