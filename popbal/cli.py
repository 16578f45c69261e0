"""The ``popbal`` command line."""

from __future__ import annotations

import argparse
import sys

from popbal.commands import COMMANDS


def build_parser() -> argparse.ArgumentParser:
    """Parser with one subcommand per module of :mod:`popbal.commands`."""
    parser = argparse.ArgumentParser(prog="popbal", description="Size segregation in flowing granular beds.")
    from popbal import __version__

    parser.add_argument("--version", action="version", version=f"popbal {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run a subcommand; input errors are reported as ``popbal: error: ...`` with exit code 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (ValueError, TypeError, FileNotFoundError, FloatingPointError) as error:
        parser.exit(2, f"popbal {args.command}: error: {error}\n")


if __name__ == "__main__":
    sys.exit(main())
