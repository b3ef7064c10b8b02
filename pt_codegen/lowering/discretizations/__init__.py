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

from dataclasses import dataclass, field
from types import ModuleType, SimpleNamespace

import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.lowering.ir import Constant, Field, LetBuilder


def sym(name: str) -> sp.Symbol:
    """The real SymPy symbol every module of the step uses for ``name``."""
    return sp.Symbol(name, real=True)


@dataclass
class StepContext:
    """What every part of the step reads: the design, its scheme and symbols, the statement
    builder, the time t_k and the generation-time constants collected so far."""

    design: Design
    method: str
    scheme: ModuleType
    P: SimpleNamespace
    lb: LetBuilder
    timed: bool  # the step has a sample counter (some gain depends on time)
    measured: bool  # the velocity is an input
    t: sp.Symbol
    t_expr: sp.Expr | None
    rate: int | None  # 1/Ts as an integer (float32 steps), or None
    model: tuple | None  # (phi, bd, constants, data) of the exact ZOH of (2), or None
    constants: list[Constant] = field(default_factory=list)

    @property
    def y(self) -> sp.Symbol:
        return sym("y")

    @property
    def v(self) -> sp.Symbol | None:
        return sym("v") if self.measured else None

    @property
    def xh(self) -> list[sp.Symbol]:
        return [sym(n) for n in self.scheme.STATE]

    @property
    def Ts(self) -> sp.Symbol:
        return sym("Ts")

    @property
    def u_prev(self) -> sp.Symbol:
        return sym("u_prev")

    def velocity(self, xs: list[sp.Expr]) -> sp.Expr:
        """The velocity the observer reads: the measured one, else the estimate xs2."""
        return self.v if self.measured else xs[1]


class Discretization:
    """The interface (and the defaults) of one discretization method."""

    name = ""
    #: State fields the method adds (after the observer state, u_prev and the counter).
    state: tuple[Field, ...] = ()
    #: Fields that only cache values (the manifest lists them).
    cache_fields: tuple[str, ...] = ()

    def before_controller(self, ctx: StepContext) -> None:
        """Let what the method computes before the control law (default: nothing)."""

    def update(self, ctx: StepContext, u: sp.Expr) -> list[sp.Symbol]:
        """Let the next observer state with command ``u``; returns its symbols."""
        raise NotImplementedError

    def prediction(self, ctx: StepContext) -> list[sp.Expr]:
        """The model-only estimate at t_k + Ts (held u_prev, no measurement), as expressions."""
        raise NotImplementedError

    def next_state(self, ctx: StepContext) -> dict[str, sp.Expr]:
        """Next values of the fields of :attr:`state`."""
        return {}

    def state_init(self) -> dict[str, sp.Expr]:
        """Initial values of the fields of :attr:`state`."""
        return {}

    def notes(self, ctx: StepContext) -> list[str]:
        """Header lines about the method (after the discretization line)."""
        return []


def model_rhs(ctx: StepContext, xs: list[sp.Expr], u: sp.Expr, gain) -> list[sp.Expr]:
    """The observer's right-hand side with no measurement: y and v replaced by the estimates
    xs1, xs2, so the innovation y - xs1 vanishes and only the model (2) is left (every
    correction term carries the innovation, so the gain's value does not matter)."""
    return ctx.scheme.observer_rhs(ctx.P, xs, xs[0], xs[1], u, gain)


def get_discretization(method: str) -> Discretization:
    """A fresh object for ``method`` (euler, rk4 or zoh)."""
    from pt_codegen.lowering.discretizations.euler import Euler
    from pt_codegen.lowering.discretizations.rk4 import RK4
    from pt_codegen.lowering.discretizations.zoh_observer import ZOH

    methods = {"euler": Euler, "rk4": RK4, "zoh": ZOH}
    if method not in methods:
        raise ValueError(f"unknown discretization {method!r}; allowed: {', '.join(methods)}")
    return methods[method]()
