"""What the rows of the PTESO-based PTSMC's report (:mod:`.pteso_ptsmc`, :mod:`.pteso_ptsmc_sampled`)
share: the scheme's parameter symbols, the design's values of them and strict relations."""
from __future__ import annotations

import sympy as sp

from pt_codegen.analysis.conditions.ptsmc import lemma2_value
from pt_codegen.design.design import Design
from pt_codegen.model.schemes import pteso_ptsmc as scheme

P = scheme.symbols()


def gt(a, b) -> sp.Relational:
    """a > b, unevaluated (a row's form)."""
    return sp.StrictGreaterThan(a, b, evaluate=False)


def lt(a, b) -> sp.Relational:
    """a < b, unevaluated (a row's form)."""
    return sp.StrictLessThan(a, b, evaluate=False)


def params(design: Design) -> dict[str, float]:
    """The design's value of each of the scheme's parameters, by name."""
    return {k: float(design.param(k)) for k in vars(P)}


def value(expr: sp.Expr, design: Design, extra: dict | None = None) -> float:
    """``expr`` evaluated at the design's parameters, Lemma 2's constant and ``extra``."""
    subs = {getattr(P, k): v for k, v in params(design).items()}
    return float(sp.N(sp.sympify(expr).xreplace({**subs, **lemma2_value(), **(extra or {})})))
