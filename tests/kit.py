"""Where the tests find the checkout: its root and the folders under it that tests read,
named once here instead of counted up from each test file's own place."""

from __future__ import annotations

from pathlib import Path

#: The checkout (the folder holding pyproject.toml).
ROOT = Path(__file__).resolve().parents[1]
#: The package's sources.
PACKAGE = ROOT / "twin"
#: The bundled arm configs, clips and example files.
CONFIG = ROOT / "config"
#: The maintenance scripts (model generator, docs pictures).
TOOLS = ROOT / "tools"
#: The tests' own data files.
DATA = ROOT / "tests" / "data"
#: The robot descriptions (URDF, xacro) among them.
DESCRIPTIONS = DATA / "descriptions"
#: Models shared beside the checkout (absent in most checkouts: tests that need them skip).
SHARED_MODELS = ROOT.parent / "shared" / "models"
