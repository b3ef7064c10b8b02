"""The search space of ``tune``: the scheme's gains that are run-time members of its generated step.

A key is searched when its :class:`~pt_codegen.core.spec.ParamSpec` (the scheme's ``SPECS``, the
Scheme protocol) is a plain positive number (``lo = 0`` open, no upper bound) of the observer or the
controller, is not an initial state (``STATE_INIT``), and is a member of the generated step's params
struct (set at run time, so one build serves every candidate).  Prescribed times (positive keys in
seconds: T1, T2) are searched only with ``--times``.  Gains folded into the generated code (the zoh
pole pattern l1..l3 of pteso_ptsmc, phi1..phi3 of spteso_ptnsmc) are held at their design values
and listed as such: each value would be one generation and one C build.

Each key is searched log-uniformly over [x0 / span, x0 * span] around its start value x0 (``--span``,
default SPAN; times: TIME_SPAN), the start itself the first candidate.
"""
from __future__ import annotations

from dataclasses import dataclass

from pt_codegen.design.design import Design
from pt_codegen.model.schemes import get_scheme

#: Factor each side of a gain's start value (default of --span) and the range --span accepts.
SPAN = 10.0
SPAN_RANGE = (1.5, 1000.0)
#: Factor each side of a prescribed time's start value (with --times).
TIME_SPAN = 2.0
SECTIONS = ("observer", "controller")


@dataclass(frozen=True)
class Dimension:
    """One searched key: its design path, start value and log-uniform range."""

    key: str  # section.key, as in a design file
    start: float
    lo: float
    hi: float
    time: bool = False


def _is_gain(spec) -> bool:
    return (spec.kind == "float" and spec.section in SECTIONS and spec.lo == 0.0 and spec.lo_open
            and spec.hi is None)


def runtime_members(design: Design) -> frozenset[str]:
    """Members of the generated step's params struct (generates the design once, cached)."""
    from pt_codegen.toolchain.build import load_manifest
    from pt_codegen.toolchain.steppers import generated_dir_for

    m = load_manifest(generated_dir_for(design))
    return frozenset(f["name"] for f in m["structs"]["params"]["fields"])


def search_space(design: Design, times: bool = False, span: float = SPAN) -> tuple[list[Dimension], list[str]]:
    """(the searched dimensions, the gains held because they are folded into the code); ``span``:
    the factor each side of a gain's start value."""
    scheme = get_scheme(design.scheme)
    inits = set(scheme.STATE_INIT.values())
    members = runtime_members(design)
    dims, folded = [], []
    for spec in scheme.SPECS:
        if not _is_gain(spec) or spec.key in inits or spec.path not in design.values:
            continue
        is_time = spec.unit == "s"
        if is_time and not times:
            continue
        if spec.key not in members:
            folded.append(spec.path)
            continue
        x0 = float(design.get(spec.path))
        f = TIME_SPAN if is_time else span
        dims.append(Dimension(spec.path, x0, x0 / f, x0 * f, is_time))
    return dims, folded

