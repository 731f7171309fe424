"""``python -m twin.hardware.sim``: the same as ``twin sim-bus`` (and the SimBusProcess child)."""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--control-fd" in argv:
        from twin.hardware.sim.server import child_main

        ap = argparse.ArgumentParser(prog="python -m twin.hardware.sim")
        ap.add_argument("--control-fd", type=int, required=True)
        ap.add_argument("--spec", required=True)
        args = ap.parse_args(argv)
        spec = json.loads(args.spec)
        bus = spec["bus"]
        if bus.get("models"):
            bus["models"] = {int(k): v for k, v in bus["models"].items()}
        child_main(
            args.control_fd,
            bus,
            spec["true_timing"],
            spec.get("latency_s", 0.0),
            spec.get("realtime", False),
        )
        return 0
    from twin.cli.main import main as cli_main

    return cli_main(["sim-bus", *argv])


if __name__ == "__main__":
    sys.exit(main())
