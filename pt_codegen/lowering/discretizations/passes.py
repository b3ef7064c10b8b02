"""The optimisation passes over the assembled step, in their order:

1. :func:`~pt_codegen.ir.statements.drop_unused`: statements nothing reads are dropped (before CSE;
   build_step calls it on the body, the outputs and the next state as roots);
2. :func:`~pt_codegen.ir.statements.fold_reciprocals`: a division by a generation-time constant becomes a
   multiplication by its reciprocal, rounded once (step and prediction share the ``inv_*``);
3. :func:`~pt_codegen.ir.statements.common_subexpressions`: SymPy's CSE over each straight run.
"""
from __future__ import annotations

from dataclasses import dataclass

from pt_codegen.ir.statements import Constant, Statement, common_subexpressions, fold_reciprocals


@dataclass
class Optimised:
    """The step's body and prediction after the passes, the constants the fold added and the
    statements before the folding and CSE (``source``: what CasADi may evaluate)."""

    body: list[Statement]
    predict: list[Statement]
    inverses: list[Constant]
    source: dict


def optimise(body: list[Statement], predict: list[Statement], constants: list[Constant]) -> Optimised:
    """Passes 2 and 3 on the (pruned) body and the prediction.

    The step and the prediction fold the same reciprocals (one inv_* constant each); the fold
    maps statements one to one, so the joint list splits back at len(body).  Not the sample
    rate: t_k = k/rate must stay one correctly rounded division (k*(1/rate) is not, and would
    move a phase switch in float32).
    """
    foldable = [c for c in constants if str(c.symbol) != "rate"]
    source = {"body": list(body), "predict": list(predict), "constants": list(constants)}
    folded, inverses = fold_reciprocals(list(body) + list(predict), foldable)
    body, predict = folded[:len(body)], folded[len(body):]
    return Optimised(common_subexpressions(body), common_subexpressions(predict, prefix="ptmp"), inverses, source)
