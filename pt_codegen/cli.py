"""Command-line interface: ``pt-codegen <command> --help`` for each command.

Exit codes: 0 success, 1 a check failed (verification, conditions), 2 bad usage or bad input
(including a file or folder that cannot be read or written), 3 an internal error (a bug: the
one-line message asks for a report; ``PT_CODEGEN_TRACEBACK=1`` shows the traceback).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from pt_codegen.core.spec import DesignError, shown

#: Exit status of an unexpected exception (a bug in pt-codegen, never bad input).
EXIT_INTERNAL = 3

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
    "pt_codegen.commands.robustness",
    "pt_codegen.commands.tune",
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
    # Floating-point warnings of NumPy/SciPy (overflow in a condition's evaluation...) are
    # not messages for the user: the result they concern is reported as it is.
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DesignError as exc:
        print(f"pt-codegen: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"'{shown(exc.filename, None)}': " if exc.filename else ""
        print(f"pt-codegen: error: {where}{shown(exc.strerror or exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pt-codegen: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 -- the last line of defence: no traceback for the user
        if os.environ.get("PT_CODEGEN_TRACEBACK"):
            raise
        print(f"pt-codegen: internal error: {type(exc).__name__}: {shown(exc)} (a bug in pt-codegen: please report it "
              "with the command line; PT_CODEGEN_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
