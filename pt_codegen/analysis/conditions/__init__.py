"""Lyapunov gain conditions, derived symbolically from the scheme definitions and checked for a design.

A scheme names its condition set in its optional ``CONDITIONS`` attribute (the scheme contract,
:mod:`pt_codegen.model.schemes.protocol`): a dotted module name, data in the model layer, which
never imports analysis.  That module provides ``conditions(design, observations, full) ->
list[Condition]``; this package imports it when a design of the scheme is checked.  A scheme
without ``CONDITIONS`` has no conditions: ``generate`` and ``sweep`` then check none.  To add
conditions for a scheme, write ``pt_codegen/analysis/conditions/<scheme>.py`` (or any importable
module) with that function and name it in the scheme's ``CONDITIONS``.
"""
from __future__ import annotations

import importlib
from typing import Callable

from pt_codegen.design.design import Design, changed_values
from pt_codegen.core.spec import DesignError
from pt_codegen.model.schemes import SCHEMES
from pt_codegen.model.schemes.protocol import option
from pt_codegen.analysis.conditions.model import FAILS, HOLDS, UNCHECKED, Condition, Report
from pt_codegen.analysis.conditions.observed import RATES, Observations, observe

__all__ = ["condition_sets", "Condition", "Report", "check_design", "has_conditions", "failing_conditions", "deployed_rows",
           "has_deployed_rows",
           "RATES", "Observations", "observe", "HOLDS", "FAILS", "UNCHECKED"]


def condition_sets() -> dict[str, str]:
    """Scheme name -> the module of its conditions, for every registered scheme that has one."""
    return {name: option(scheme, "CONDITIONS") for name, scheme in SCHEMES.items()
            if option(scheme, "CONDITIONS") is not None}


def has_conditions(scheme: str) -> bool:
    """Whether the registered scheme ``scheme`` names a condition set."""
    return scheme in condition_sets()


def _conditions_module(scheme: str):
    sets = condition_sets()
    if scheme not in sets:
        raise DesignError(f"no gain conditions are known for design {scheme!r}; known: {', '.join(sorted(sets))}")
    try:
        module = importlib.import_module(sets[scheme])
    except ImportError as exc:
        raise DesignError(f"design {scheme!r}: its CONDITIONS module {sets[scheme]!r} cannot be imported: {exc}") from None
    return module


def _conditions_function(scheme: str) -> Callable[..., list[Condition]]:
    sets = condition_sets()
    module = _conditions_module(scheme)
    if not callable(getattr(module, "conditions", None)):
        raise DesignError(f"design {scheme!r}: its CONDITIONS module {sets[scheme]!r} has no function 'conditions'")
    return module.conditions


def check_design(design: Design, rates: tuple[str, ...] = (), full: bool = True) -> Report:
    """The conditions report of ``design``; ``rates`` ('sampled', 'continuous') adds simulations;
    ``full=False`` keeps only the rows that can gate (faster: no derivations, no other
    discretizations)."""
    import sympy.core.random as sympy_random

    # simplify/equals probe expressions at random points: a fixed seed makes every report's
    # derivation take the same path (and time) in every process
    sympy_random.seed(20261214)
    fn = _conditions_function(design.scheme)
    obs = [observe(design, r) for r in rates]
    try:
        rows = fn(design, obs, full)
    except DesignError:
        raise
    except (ArithmeticError, ValueError, TypeError) as exc:
        # Values inside every key's range whose conditions overflow or leave the reals in
        # double (e.g. l1 = 1e20: the Lyapunov matrix is no longer positive definite in
        # floating point): the design is numerically infeasible, i.e. bad input.
        changed = ", ".join(f"'{k}' = {v!r}" for k, v in changed_values(design).items()) or "none"
        raise DesignError(f"{design.sources[-1]}: the gain conditions cannot be evaluated in double precision for this "
                          f"design ({type(exc).__name__}: {exc}); keys changed from preset {design.preset}: {changed}; "
                          "bring them closer to the preset's") from None
    settings = (
        ("Ts", f"{design.Ts:g} s"),
        ("discretization", design.discretization),
        ("velocity", design.velocity),
        ("limits", "none" if design.limits is None else f"[{design.limits[0]:g}, {design.limits[1]:g}] V"),
    )
    return Report(design.name, design.scheme, design.preset, design.sources, settings, tuple(rows),
                  tuple(o.label for o in obs))


def failing_conditions(design: Design) -> list[Condition]:
    """The gating rows that fail without simulation (what ``generate`` warns about); empty for a
    scheme without a condition set."""
    if not has_conditions(design.scheme):
        return []
    return check_design(design, full=False).failing


def has_deployed_rows(scheme: str) -> bool:
    """Whether the condition module of ``scheme`` carries the deployed-loop rows (the margins of
    the generated step, :mod:`.margins`, whose linearisation assumes the scheme's steady phase)."""
    return has_conditions(scheme) and callable(getattr(_conditions_module(scheme), "deployed_rows", None))


def deployed_rows(design: Design, prog=None) -> list[Condition]:
    """The rows of the full report that describe the loop as deployed (the predicted margins of
    the generated step), which ``check_design(full=False)`` leaves out: the condition module's
    optional ``deployed_rows(design, prog)``; empty for a scheme whose module has none.  ``prog``:
    the design's built step (the module builds it when None)."""
    if not has_conditions(design.scheme):
        return []
    fn = getattr(_conditions_module(design.scheme), "deployed_rows", None)
    return list(fn(design, prog)) if callable(fn) else []
