"""`discmahn-soc`: one entry point; each command lives beside the code it drives.

Every command module has `register(subparsers)`, which adds its parser and sets `func`.
Expected failures (DiscmahnError) become one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from discmahn.errors import DiscmahnError

# module path of each top-level command and of each `bench` subcommand
COMMANDS = ["discmahn.map_command", "discmahn.planning.command", "discmahn.network.camera", "discmahn.network.manage",
            "discmahn.simulate", "discmahn.robots.client"]
BENCHES = [
    "discmahn.bench.gng", "discmahn.bench.accel", "discmahn.bench.dastar", "discmahn.bench.scenarios",
    "discmahn.bench.graphs", "discmahn.bench.network", "discmahn.bench.dynamic", "discmahn.bench.fleet",
    "discmahn.bench.mapf",
]


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line `discmahn-soc: error: ...` like every other failure."""

    def error(self, message: str) -> None:
        command = self.prog.removeprefix("discmahn-soc").strip()
        self.exit(2, f"discmahn-soc: error: {command + ': ' if command else ''}{message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="discmahn-soc", description="DISCMAHN-SoC: decentralised smart-camera mapping and AGV navigation")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    bench = sub.add_parser("bench", help="benchmarks that print tables (or --json)")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    for name in BENCHES:
        importlib.import_module(name).register(bench_sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DiscmahnError as exc:
        print(f"discmahn-soc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("discmahn-soc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
