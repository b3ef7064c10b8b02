"""Command-line interface: ``pt-codegen <command> --help`` for each command.

Exit codes: 0 success, 1 a check failed (verification, conditions), 2 bad usage or bad input.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from .spec import DesignError

#: Modules that each provide ``add_parser(subparsers)``; the parser's ``func`` runs the command.
COMMANDS = [
    "pt_codegen.commands.generate",
    "pt_codegen.commands.verify",
    "pt_codegen.commands.simulate",
    "pt_codegen.commands.reproduce",
    "pt_codegen.commands.conditions",
    "pt_codegen.commands.pil",
    "pt_codegen.commands.fmu",
    "pt_codegen.commands.sweep",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pt-codegen",
        description="Prescribed-time ESO + sliding-mode control: symbolic design to verified C99.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    warnings.filterwarnings("ignore", message=".*pkg_resources.*")
    warnings.filterwarnings("ignore", message=".*already imported.*")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DesignError as exc:
        print(f"pt-codegen: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
