"""What every observer discretization shares: the step context, the interface and the
model-only right-hand side (the registry of methods is the package's ``__init__``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType, SimpleNamespace

import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.ir.statements import Constant, Field, LetBuilder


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
    #: the position the observer and the law read instead of y (design.noise_std), or None
    position: sp.Expr | None = None
    #: next values of the state the ramp estimate's innovation filter keeps (design.ramp_gain < 1)
    ramp_next: dict = field(default_factory=dict)

    @property
    def y(self) -> sp.Expr:
        """The position the step reads: y, or its filtered value (:mod:`pt_codegen.lowering.position`)."""
        return sym("y") if self.position is None else self.position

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

    def dhat_rate(self, ctx: StepContext) -> sp.Expr | None:
        """d_hat' over the coming sample, known before the control law (None: not before it)."""
        return None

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
