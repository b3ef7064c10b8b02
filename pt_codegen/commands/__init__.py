"""One module per CLI command; each has ``add_parser(subparsers)``."""
from __future__ import annotations

import argparse

from pt_codegen.design.design import CONTROLLERS, DELAYS, DISCRETIZATIONS, PRECISIONS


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
    """The design the arguments name: preset, then --design-file, then the options, validated
    once (so --discretization rk4 applies before the zoh-only checks of the preset's default)."""
    from pt_codegen.design.design import load_design

    options = {f"design.{k}": (f"--{k}", getattr(args, k)) for k in ("discretization", "controller", "delay", "precision")
               if getattr(args, k, None)}
    return load_design(args.design, args.preset, args.design_file, options)


#: Seeds accepted by every command: numpy's legacy range (RandomState, np.random.seed), which
#: default_rng and SeedSequence accept as well.
SEED_MAX = 2**32 - 1


def check_number(option: str, value: float | int | None, lo: float | int, hi: float | int,
                 what: str = "a number") -> None:
    """Refuse (DesignError: one line naming ``option``, the value and the allowed range; exit 2)
    a ``value`` that is not finite or not in [lo, hi]; None (option not given) passes."""
    import math

    from pt_codegen.core.spec import DesignError, shown

    if value is None:
        return
    if not math.isfinite(value) or not lo <= value <= hi:
        span = ", ".join(str(x) if isinstance(x, int) else f"{x:g}" for x in (lo, hi))
        raise DesignError(f"{option} {shown(repr(value))}: must be {what} in [{span}]")
