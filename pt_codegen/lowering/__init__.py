"""The lowering: a design's StepProgram -> one step list holding the whole step
(:mod:`.step`) -> single-operation statements (:mod:`.ops`), which the backends print."""
from __future__ import annotations

from pt_codegen.ir.statements import StepProgram
from pt_codegen.lowering.nodes import Function
from pt_codegen.lowering.ops import ExpandCall, Lowerer
from pt_codegen.lowering.sink import lazy_selects
from pt_codegen.lowering.step import (check_list, environment, init_environment, init_list, real_type, recheck_list,
                                      step_check_list, whole_step)


def lower_program(prog: StepProgram, expand_call: ExpandCall | None = None) -> tuple[Function, Function]:
    """The ``init`` and ``step`` functions of ``prog`` as op lists (the step's selects with
    costly arms as branches: :mod:`.sink`)."""
    real = real_type(prog)
    init = Lowerer(init_environment(prog), real, expand_call).lower(init_list(prog))
    step = lazy_selects(Lowerer(environment(prog), real, expand_call).lower(whole_step(prog)))
    return Function("init", init), Function("step", step)


def lower_check(prog: StepProgram) -> Function:
    """The ``check_params`` function of ``prog`` as an op list."""
    return Function("check_params", Lowerer(init_environment(prog), real_type(prog)).lower(check_list(prog)))


def lower_step_check(prog: StepProgram) -> Function:
    """``step_params_ok``, the rules over what the step reads (printed once), as an op list."""
    return Function("step_params_ok", Lowerer(init_environment(prog), real_type(prog)).lower(step_check_list(prog)))


def lower_recheck(prog: StepProgram) -> Function | None:
    """The step's out-of-line parameter check as an op list, or None (no check cache)."""
    if not prog.seen_fields:
        return None
    return Function("recheck_params", Lowerer(environment(prog), real_type(prog)).lower(recheck_list(prog)))
