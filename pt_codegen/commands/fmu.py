"""``pt-codegen fmu DIR``: the step as an FMI 2.0 co-simulation FMU (sources + host binary)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pt_codegen.core.spec import shown


def add_parser(sub) -> None:
    p = sub.add_parser("fmu", help="wrap a generated design as an FMI 2.0 co-simulation FMU",
                       description="Write DIR's step as an FMI 2.0 co-simulation FMU: modelDescription.xml, the C sources "
                                   "(the generated step and an FMI wrapper) and a binary for this host (gcc). Inputs, "
                                   "outputs and run-time parameters become FMU variables; the communication step must be "
                                   "a whole number of samples.")
    p.add_argument("dir", metavar="DIR", help="a generated design folder (with manifest.json)")
    p.add_argument("--out", metavar="F", help="the .fmu to write (default: <name>.fmu in the current folder)")
    p.add_argument("--force", action="store_true", help="replace F if it exists (a regular file; never a folder)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.toolchain.build import CompilerMissing, load_manifest
    from pt_codegen.codegen.outfolder import output_file
    from pt_codegen.fmu.build import FmuError, build_fmu

    gen = Path(args.dir)
    where = f"'{shown(gen, None)}'"
    if not (gen / "manifest.json").is_file():
        print(f"pt-codegen: error: {where}: no manifest.json (not a generated design folder)", file=sys.stderr)
        return 2
    try:
        name = load_manifest(gen)["name"]
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(f"name {shown(repr(name))} is not a C identifier")
    except (ValueError, KeyError, TypeError) as exc:
        print(f"pt-codegen: error: {where}/manifest.json: not a pt-codegen manifest ({shown(exc)})", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path(f"{name}.fmu")
    if out.suffix != ".fmu":
        print(f"pt-codegen: error: --out '{shown(out, None)}': must end in .fmu", file=sys.stderr)
        return 2
    try:
        with output_file(out, "--out", force=args.force) as tmp:  # checked and locked before the build
            build_fmu(gen, tmp)
    except (FmuError, CompilerMissing) as exc:
        print(f"pt-codegen: error: {shown(exc, None)}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"fmu: FAILED: {shown(exc, 4000)}", file=sys.stderr)
        return 1
    print(f"wrote {shown(out, None)}")
    return 0
