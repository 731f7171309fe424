"""The one entry point for model files: load_model picks the importer by suffix
(.urdf and .xacro through twin.assets.urdf, everything else through libassimp)
after checking that the file exists and can be read."""

from __future__ import annotations

from pathlib import Path

from twin.assets.assimp.importer import import_model
from twin.assets.model import Model
from twin.assets.urdf import is_urdf, load_urdf
from twin.errors import ModelError
from twin.paths import data_path


def default_model_path() -> Path:
    """The bundled OpenMANIPULATOR-X model (models/openmanipulator_x.gltf)."""
    return data_path("models", "openmanipulator_x.gltf")


def load_model(
    path=None,
    *,
    name: str | None = None,
    package_paths: dict[str, Path] | None = None,
    xacro_args: dict[str, str] | None = None,
) -> Model:
    """Import the model file at path (None: the bundled arm); see
    twin.assets.assimp.importer for the rules.

    .urdf and .xacro files go to twin.assets.urdf (package_paths: {package: folder}
    for package:// URIs, xacro_args: $(arg) values)."""
    path = default_model_path() if path is None else Path(path)
    if not path.exists():
        hint = (
            " (the bundled model: run `python tools/make_arm.py`)"
            if path == default_model_path()
            else ""
        )
        raise ModelError(f"{path}: no such model file{hint}")
    if path.is_dir():
        raise ModelError(f"{path}: is a folder, not a model file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(1)
    except OSError as exc:
        raise ModelError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not head:
        raise ModelError(f"{path}: the file is empty")
    if is_urdf(path):
        return load_urdf(
            path,
            name=name,
            package_paths=package_paths,
            xacro_args=xacro_args,
            load_mesh=load_model,
        )
    return import_model(path, name=name)
