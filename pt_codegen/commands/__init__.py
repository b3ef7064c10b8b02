"""One module per CLI command; each has ``add_parser(subparsers)``."""
from __future__ import annotations

import argparse

from ..design import CONTROLLERS, DELAYS, DISCRETIZATIONS, PRECISIONS


def add_design_args(p: argparse.ArgumentParser) -> None:
    """DESIGN --preset P [--design-file F]: how every command names a design."""
    p.add_argument("design", metavar="DESIGN", help="design name, e.g. pteso_ptsmc")
    p.add_argument("--preset", default="sim-a", help="preset to start from (default: sim-a)")
    p.add_argument("--design-file", metavar="F", help="TOML file overriding preset keys")
    p.add_argument("--discretization", choices=DISCRETIZATIONS, help="override design.discretization")
    p.add_argument("--controller", choices=CONTROLLERS, help="override design.controller (sampling of the control law)")
    p.add_argument("--delay", choices=DELAYS, help="override design.delay (computation delay in samples)")
    p.add_argument("--precision", choices=PRECISIONS,
                   help="override design.precision: double (float64) or single (float32, name suffix _f32)")


def load_from_args(args: argparse.Namespace):
    from ..design import load_design

    design = load_design(args.design, args.preset, args.design_file)
    if getattr(args, "discretization", None):
        design = design.with_values("option --discretization", design__discretization=args.discretization)
    if getattr(args, "controller", None):
        design = design.with_values("option --controller", design__controller=args.controller)
    if getattr(args, "delay", None):
        design = design.with_values("option --delay", design__delay=args.delay)
    if getattr(args, "precision", None):
        design = design.with_values("option --precision", design__precision=args.precision)
    return design
