"""The `twin` command line. Subcommands are registered in COMMAND_MODULES only.

Each listed module defines ``register(subparsers)``, which adds its parser(s)
and sets ``func`` (a callable taking the parsed args, returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from twin import __version__
from twin.errors import TwinError
from twin.exit_guard import describe, exit_guard, exit_status

COMMAND_MODULES: tuple[str, ...] = (
    "twin.cli.demo",
    "twin.cli.clip",
    "twin.cli.model",
    "twin.cli.bench",
    "twin.cli.arm",
    "twin.cli.config",
    "twin.cli.sim_bus",
    "twin.cli.serve",
    "twin.cli.render",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin",
        description=(
            "Digital twin of a DYNAMIXEL robot arm: keyframe animation of a rigged model, "
            "GPU skinning and Phong lighting, and the same joint angles streamed to "
            "servos (drive) or read back from them (mirror). Defaults are embedded: the "
            "bundled OpenMANIPULATOR-X model, its default clip and joint map; hardware "
            "commands take --sim for a simulated servo bus instead of --port. Start with "
            "`twin demo`."
        ),
    )
    parser.add_argument("--version", action="version", version=f"twin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with exit_guard():
            return int(args.func(args) or 0)
    except TwinError as exc:
        print(f"twin: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP (see twin.exit_guard)
        try:
            print(f"twin: {describe(exc)}", file=sys.stderr)
        except OSError:
            pass
        return exit_status(exc)
    except BrokenPipeError:
        # the reader went away (`twin clip show | head -3`): stop writing, as a C tool would
        _silence_stdout()
        return 141


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
