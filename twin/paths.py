"""Where the project's data lives: models/, config/ and shaders/.

In a checkout (and an editable install) they stand beside the package; a wheel
installs them under <prefix>/share/twin (pyproject's data-files)."""

from __future__ import annotations

import sys
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    if (_CHECKOUT / "config").is_dir() and (_CHECKOUT / "shaders").is_dir():
        return _CHECKOUT
    installed = Path(sys.prefix) / "share" / "twin"
    return installed if installed.is_dir() else _CHECKOUT


def data_path(*parts: str) -> Path:
    return data_root().joinpath(*parts)
