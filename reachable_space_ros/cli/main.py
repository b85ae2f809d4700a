"""`reachable-space`: one command, one module per subcommand.

Each subcommand module in this package defines `HELP` (one line), `add_arguments(parser)` and
`run(args) -> int`; it raises `CliError` (cli/errors.py) for a user error, and any other error of
the package (`ReachableSpaceError`) it lets through is printed as one line too (exit code 2).
Modules are imported only when their subcommand runs, so `reachable-space polytope` never pays
for rclpy and a broken optional piece cannot take the others down.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from reachable_space_ros.core.errors import ReachableSpaceError

# subcommand -> module in reachable_space_ros.cli
SUBCOMMANDS: dict[str, str] = {
    "polytope": "polytope",
    "evaluate": "evaluate",
    "record": "record",
    "play": "play",
    "replay": "replay",
    "render": "render",
    "simulate": "simulate",
    "demo": "demo",
    "view": "view",
}


def _load(name: str):
    return importlib.import_module(f"reachable_space_ros.cli.{SUBCOMMANDS[name]}")


def build_parser(argv: Sequence[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reachable-space",
        description="Reachable-space polytopes of robot arms (Skuric, Padois, Daney 2022).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    # Only the chosen subcommand's module is imported; the others are listed by name.
    chosen = next((a for a in argv if a in SUBCOMMANDS), None)
    for name in SUBCOMMANDS:
        if name == chosen:
            module = _load(name)
            p = sub.add_parser(name, help=module.HELP, description=module.HELP)
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
        else:
            sub.add_parser(name, help=f"see `reachable-space {name} --help`")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except ReachableSpaceError as exc:  # CliError, or any error of ours a subcommand let through
        print(f"reachable-space {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
