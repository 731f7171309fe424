"""The command-line face of model loading: --model FILE and --package-path NAME=DIR,
and which model a command uses (--model, else the config's `model`, else the
bundled arm)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_package_path_argument(p) -> None:
    p.add_argument(
        "--package-path",
        action="append",
        default=[],
        metavar="NAME=DIR",
        help="where ROS package NAME lives, for package:// URIs and $(find NAME) of a URDF "
        "or xacro model (repeatable; also found beside the file, or via ROS_PACKAGE_PATH)",
    )


def add_model_arguments(p, help: str | None = None) -> None:
    """--model FILE and --package-path NAME=DIR on a parser or group."""
    p.add_argument(
        "--model",
        metavar="FILE",
        help=help
        or "model file: .urdf, .xacro, .gltf, ... (default: the config's model, else the "
        "bundled arm)",
    )
    add_package_path_argument(p)


def model_path(args: argparse.Namespace, config=None) -> Path | None:
    """--model, else the config's model, else None (the bundled arm)."""
    given = getattr(args, "model", None)
    if given:
        return Path(given)
    return getattr(config, "model", None) if config is not None else None


def load_model_arg(path, args: argparse.Namespace | None = None, packages=None):
    """load_model(path) with packages ({NAME: folder}) and args' --package-path (which
    wins)."""
    from twin.assets import load_model
    from twin.assets.packages import parse_package_paths

    paths = dict(packages or {})
    paths.update(parse_package_paths(getattr(args, "package_path", None) or []))
    return load_model(path, package_paths=paths)


def load_model_for(args: argparse.Namespace, config=None):
    """The model a command uses (see model_path), with the config's [package_paths]
    and --package-path."""
    packages = getattr(config, "package_paths", None) if config is not None else None
    return load_model_arg(model_path(args, config), args, packages)
