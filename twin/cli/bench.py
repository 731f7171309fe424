"""`twin bench`: run the benchmarks, print a table or one JSON object."""

from __future__ import annotations

import argparse
import json
import sys

from twin.bench import BENCHMARK_MODULES, run_all


def register(sub) -> None:
    names = ", ".join(m.rsplit(".", 1)[-1] for m in BENCHMARK_MODULES)
    p = sub.add_parser(
        "bench",
        help="run the benchmarks and print their figures",
        description=(
            "Run the project's benchmarks. Each figure that has a reference (the thesis's "
            "per-bone loop, the bus's wire-time limit) measures it in the same run. "
            f"Groups: {names}."
        ),
    )
    p.add_argument("--json", action="store_true", help="print one JSON object of figures")
    p.add_argument("--only", help="comma-separated groups to run (default: all)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for smoke tests)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    only = [s.strip() for s in args.only.split(",")] if args.only else None

    def progress(group: str) -> None:
        print(f"bench: {group} ...", file=sys.stderr, flush=True)

    figures, errors = run_all(only=only, quick=args.quick, progress=progress)
    if args.json:
        out: dict[str, object] = dict(figures)
        if errors:
            out["errors"] = errors
        print(json.dumps(out, indent=2, sort_keys=True))
    else:
        width = max((len(k) for k in figures), default=10)
        for key in sorted(figures):
            print(f"{key:<{width}}  {figures[key]:>12.3f}")
        for group, why in errors.items():
            print(f"{group}: not run: {why}")
    return 0
