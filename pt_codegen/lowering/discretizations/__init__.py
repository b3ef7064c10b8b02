"""The observer discretizations over one sample Ts: one object per method behind one interface.

:func:`pt_codegen.lowering.discretize.build_step` assembles the step (inputs, time, control law, outputs,
parameters) and asks the design's :class:`Discretization` for what depends on the method:

* ``before_controller(ctx)``: statements that need only t (zoh: the observer gains, so their
  elementary functions come before the controller's values exist);
* ``update(ctx, u)``: the next estimate (named statements) with the command ``u``;
* ``prediction(ctx)``: the observer's model alone over Ts (held u_prev, no measurement) as
  expressions: the estimate a rejected sample advances with;
* ``state``, ``next_state(ctx)``, ``state_init()``, ``cache_fields``, ``notes(ctx)``: what the
  method adds to the state, its update and initial value, and to the header.

Methods: :class:`~.euler.Euler`, :class:`~.rk4.RK4` (one helper, :func:`~.rk4.rk4`, for the
update and the prediction), :class:`~.zoh_observer.ZOH`.  The optimisation passes that run on
the assembled statements are in :mod:`.passes`.
"""
from __future__ import annotations

from pt_codegen.lowering.discretizations.base import Discretization, StepContext, model_rhs, sym
from pt_codegen.lowering.discretizations.euler import Euler
from pt_codegen.lowering.discretizations.rk4 import RK4
from pt_codegen.lowering.discretizations.zoh_observer import ZOH
from pt_codegen.model.schemes.protocol import DISCRETIZATIONS

__all__ = ["METHODS", "Discretization", "StepContext", "get_discretization", "model_rhs", "sym"]

#: The observer discretizations by the name a design gives them (``design.discretization``): the
#: names are the scheme contract's :data:`~pt_codegen.model.schemes.protocol.DISCRETIZATIONS`.
METHODS: dict[str, type[Discretization]] = {m.name: m for m in (Euler, RK4, ZOH)}
if tuple(METHODS) != DISCRETIZATIONS:
    raise ImportError(f"the discretization methods {tuple(METHODS)} are not the contract's {DISCRETIZATIONS}")


def get_discretization(method: str) -> Discretization:
    """A fresh object for ``method`` (euler, rk4 or zoh)."""
    if method not in METHODS:
        raise ValueError(f"unknown discretization {method!r}; allowed: {', '.join(METHODS)}")
    return METHODS[method]()
