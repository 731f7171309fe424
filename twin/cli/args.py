"""The command-line face of model loading: --model FILE and --package-path NAME=DIR,
and which model a command uses (--model, else the config's `model`, else the
bundled arm)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
from collections.abc import Iterator
from pathlib import Path

from twin.app import HardwareHook, hardware_hook
from twin.assets.model import Model
from twin.cli.checks import baud_rate, integer
from twin.cli.endings import report_outcome
from twin.errors import TwinError
from twin.hardware.config import ArmConfig, default_config_path, load_config
from twin.hardware.realtime import REALTIME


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


def model_path(args: argparse.Namespace, config: ArmConfig | None = None) -> Path | None:
    """--model, else the config's model, else None (the bundled arm)."""
    given = getattr(args, "model", None)
    if given:
        return Path(given)
    return getattr(config, "model", None) if config is not None else None


def load_model_arg(
    path: str | Path | None,
    args: argparse.Namespace | None = None,
    packages: dict[str, Path] | None = None,
) -> Model:
    """load_model(path) with packages ({NAME: folder}) and args' --package-path (which
    wins)."""
    from twin.assets import load_model
    from twin.assets.packages import parse_package_paths

    paths = dict(packages or {})
    paths.update(parse_package_paths(getattr(args, "package_path", None) or []))
    return load_model(path, package_paths=paths)


def load_model_for(args: argparse.Namespace, config: ArmConfig | None = None) -> Model:
    """The model a command uses (see model_path), with the config's [package_paths]
    and --package-path."""
    packages = getattr(config, "package_paths", None) if config is not None else None
    return load_model_arg(model_path(args, config), args, packages)


def add_bus_arguments(p: argparse.ArgumentParser, streams: bool = True) -> None:
    """--config, --port / --sim, --baud; for commands that stream (an arm host runs the bus
    loop), --realtime."""
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"arm joint map, TOML (default: {default_config_path().name}, the OpenMANIPULATOR-X)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--port", metavar="DEVICE", help="serial device of the servo bus (default: the config's)"
    )
    where.add_argument(
        "--sim",
        action="store_true",
        help="use a simulated servo bus for the config (no arm needed)",
    )
    p.add_argument(
        "--baud", type=baud_rate(), metavar="N", help="baud rate (default: the config's)"
    )
    if streams:
        p.add_argument(
            "--realtime",
            choices=REALTIME,
            help="the bus loop's priority: auto (real-time where the OS permits), on (refuse "
            "to run without it), off (default: the config's bus.realtime, auto)",
        )


def load_bus_config(args: argparse.Namespace) -> ArmConfig:
    """The config of --config, with --realtime where given."""
    config = load_config(args.config)
    realtime = getattr(args, "realtime", None)
    return config if realtime is None else dataclasses.replace(config, realtime=realtime)


@contextlib.contextmanager
def serial_port(args: argparse.Namespace, config: ArmConfig) -> Iterator[tuple[str, int]]:
    """(device, baud rate) for args: the given port, the config's, or a started simulator."""
    baud = args.baud or config.baudrate
    if not getattr(args, "sim", False):
        yield (args.port or config.port), baud
        return
    from twin.hardware.sim import SimBusProcess

    models = {j.servo_id: j.model for j in config.joints}
    sim = SimBusProcess(
        config.servo_ids,
        models=models,
        baudrate=baud,
        true_timing=True,
        realtime=config.realtime != "off",
    )
    sim.start()
    try:
        print(f"simulated servo bus on {sim.device} ({len(models)} servos)", file=sys.stderr)
        yield sim.device, baud
    finally:
        sim.close()


def add_net_arguments(p, listen: bool) -> None:
    from twin.net import topics

    g = p.add_argument_group("network (Zenoh, in rmw_zenoh's format)")
    if listen:
        g.add_argument(
            "--listen",
            action="append",
            metavar="ENDPOINT",
            help=f"where peers connect (default {topics.DEFAULT_LISTEN}, this machine only); "
            "repeatable. A network address needs --zenoh-config with authentication and "
            "access control, or --insecure",
        )
    _add_domain_arguments(
        g,
        domain="ROS domain id, the first chunk of every key (default 0)",
        config="a Zenoh config (JSON5) with TLS, user/password and access_control settings",
    )


def _add_domain_arguments(p, domain: str, config: str) -> None:
    """--domain and --zenoh-config, with the help a host's or a peer's command gives."""
    p.add_argument("--domain", type=integer(0, 232), default=0, metavar="N", help=domain)
    p.add_argument("--zenoh-config", type=Path, metavar="FILE", help=config)


def add_connect_argument(p) -> None:
    """--connect ENDPOINT (and --domain, --zenoh-config) for mirror, drive and view."""
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="the arm served by `twin serve` at this Zenoh endpoint (e.g. "
        "tcp/192.168.1.20:7447) instead of a local port",
    )
    _add_domain_arguments(
        p,
        domain="ROS domain id (default 0)",
        config="a Zenoh config (JSON5) with the credentials the host asks for",
    )


def check_connect(args: argparse.Namespace) -> list[str]:
    from twin.net.node import check_endpoint

    if args.sim or args.port:
        raise TwinError("--connect goes without --sim and --port (the host owns the servos)")
    return [check_endpoint(args.connect, "--connect")]


def model_from_args(args: argparse.Namespace, config: ArmConfig | None = None) -> Model:
    """The Model of --model (with --package-path), else of the model the config names
    (config, or the file --config gives), else the bundled arm."""

    if config is None and not getattr(args, "model", None) and getattr(args, "config", None):
        from twin.hardware.config import load_config

        config = load_config(args.config)
    return load_model_for(args, config)


def add_hardware_arguments(group) -> None:
    """--config, --port / --sim, --baud on a parser or argument group."""

    add_bus_arguments(group)


@contextlib.contextmanager
def hardware_from_args(args: argparse.Namespace, mode: str | None) -> Iterator[HardwareHook | None]:
    """The hook for args' --config, --port / --sim and --baud (a simulated bus is
    started for --sim and closed on exit), or None when mode is None."""
    if mode is None:
        yield None
        return

    config = load_bus_config(args)
    with serial_port(args, config) as (device, baud):
        yield hardware_hook(config, device, baud, mode, report_stop=report_outcome)
