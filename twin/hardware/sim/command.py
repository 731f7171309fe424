"""`twin sim-bus`: serve a simulated servo chain on a pseudo-terminal until Ctrl-C."""

from __future__ import annotations

import sys

from twin.errors import ConfigError
from twin.hardware.sim.bus import DEFAULT_BAUDRATE, DEFAULT_IDS, DEFAULT_MODEL, make_bus
from twin.hardware.sim.server import serve_forever


def register(sub) -> None:
    p = sub.add_parser(
        "sim-bus",
        help="serve a simulated DYNAMIXEL servo chain on a pseudo-terminal",
        description=(
            "Start a simulated Protocol 2.0 servo chain (control tables, motion with "
            "profile velocity/acceleration, wire-true timing) on a pseudo-terminal and "
            "print its device path; other twin commands and any dynamixel-sdk program "
            "open that path like /dev/ttyUSB0. Serves until Ctrl-C. Defaults: the "
            "OpenMANIPULATOR-X (XM430-W350, ids 11-15, 1 Mbps), or the servos of --config."
        ),
    )
    p.add_argument("--config", metavar="FILE", help="arm config (TOML) whose servos to simulate")
    p.add_argument("--ids", help="comma-separated servo ids (default: 11,12,13,14,15)")
    p.add_argument("--model", help=f"servo model for --ids (default: {DEFAULT_MODEL})")
    p.add_argument("--baud", type=int, help="bus baud rate (default: config's, or 1000000)")
    p.add_argument(
        "--no-timing",
        action="store_true",
        help="answer at once instead of after the wire time of the bytes and return delay",
    )
    p.add_argument(
        "--return-delay",
        type=int,
        metavar="UNITS",
        help="initial Return Delay Time, 2 µs units (default: factory 250 = 500 µs)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--seed", type=int, default=0, help="seed of the fault-injection randomness")
    p.set_defaults(func=run)


def _parse_ids(text: str) -> list[int]:
    try:
        ids = [int(part) for part in text.replace(" ", "").split(",") if part]
    except ValueError:
        raise ConfigError(f"--ids {text!r}: expected comma-separated integers") from None
    if not ids:
        raise ConfigError("--ids: no ids given")
    bad = [i for i in ids if not 0 <= i <= 252]
    if bad:
        raise ConfigError(f"--ids: {bad} outside 0..252")
    if len(set(ids)) != len(ids):
        raise ConfigError(f"--ids {text!r}: duplicate ids")
    return ids


def _servos_from_config(path: str) -> tuple[list[int], dict[int, str], int]:
    from twin.hardware.config import load_config  # lazy: the config layer is optional here

    cfg = load_config(path)
    ids = [j.servo_id for j in cfg.joints]
    return ids, {j.servo_id: j.model for j in cfg.joints}, cfg.baudrate


def run(args) -> int:
    ids: list[int] = list(DEFAULT_IDS)
    models: dict[int, str] = {}
    baud = DEFAULT_BAUDRATE
    source = "OpenMANIPULATOR-X defaults"
    if args.config:
        ids, models, baud = _servos_from_config(args.config)
        source = args.config
    if args.ids:
        ids = _parse_ids(args.ids)
        models = {}
        source = "--ids"
    model = args.model or DEFAULT_MODEL
    if args.baud:
        baud = args.baud
    kwargs = {} if args.return_delay is None else {"return_delay": args.return_delay}
    bus = make_bus(ids, model, baudrate=baud, seed=args.seed, models=models, **kwargs)
    timing = not args.no_timing

    def ready(device: str) -> None:
        names = ", ".join(f"{s.id} {s.spec.name}" for s in bus.servos)
        print(
            f"sim-bus: {len(bus.servos)} servos ({names}) from {source}, {baud} baud, "
            f"{'wire-true timing' if timing else 'no timing'}",
            flush=True,
        )
        print(device, flush=True)
        print(f"sim-bus: try `twin scan --port {device}` or `twin drive --port {device}`;"
              " Ctrl-C stops", file=sys.stderr, flush=True)  # fmt: skip

    try:
        serve_forever(bus, true_timing=timing, on_ready=ready, duration_s=args.duration)
    except KeyboardInterrupt:
        print("sim-bus: stopped", file=sys.stderr)
    return 0
