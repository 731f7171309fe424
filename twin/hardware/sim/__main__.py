"""``python -m twin.hardware.sim``: the same as ``twin sim-bus`` (and the SimBusProcess child)."""

from __future__ import annotations

import json
import sys


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--control-fd" in argv:
        from twin.hardware.sim.server import child_main

        # the SimBusProcess child: `--control-fd FD --spec JSON`, from the parent alone
        control_fd = int(argv[argv.index("--control-fd") + 1])
        spec = json.loads(argv[argv.index("--spec") + 1])
        bus = spec["bus"]
        if bus.get("models"):
            bus["models"] = {int(k): v for k, v in bus["models"].items()}
        child_main(
            control_fd,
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
