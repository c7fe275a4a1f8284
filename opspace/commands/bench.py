"""``opspace bench``: per-step timings of the laws and learners (medians, with references)."""

from __future__ import annotations

import bench

from ..cli import print_json

NAME = "bench"
HELP = "time the control laws and learners per step (medians over repeated runs)"


def add_arguments(p) -> None:
    p.add_argument("--suite", action="append", choices=bench.SUITES or None, help="suite(s) to run (default: all)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--json", action="store_true", help="print JSON (otherwise a flat listing)")


def run(args) -> int:
    result = bench.run_all(args.suite, quick=args.quick)
    if args.json:
        print_json(result)
    else:
        for topic, vals in result.items():
            for key, val in vals.items() if isinstance(vals, dict) else [("", vals)]:
                print(f"{topic:12s} {key:28s} {val}")
    return 0
