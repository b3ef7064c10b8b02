"""Reference signals and disturbances, symbolic in t: the scenario of section 4.1 and the
reference signals of the experiment section (4.2).

The experiment's signals:

Each signal is a sum of sines plus an offset, x_d(t) = offset + sum_i A_i*sin(2*pi*f_i*t + phi_i),
written once as a SymPy expression; x_d' and x_d'' are obtained by differentiation.

The paper names a 5 Hz sine, a 20 Hz sine and a "composite signal" (Table 2) but gives no
amplitudes, offsets or the composite's definition.  Our choices, all starting at rest at
x_d(0) = 0 with x_d'(0) = 0 and staying within 0..20 um (the range of section 4.1's reference):

* ``sine5``:     10*sin(2*pi*5*t - pi/2) + 10
* ``sine20``:    10*sin(2*pi*20*t - pi/2) + 10
* ``composite``: 10 + 5*sin(2*pi*5*t - pi/2) + 3*sin(2*pi*10*t - pi/2) + 2*sin(2*pi*20*t - pi/2)

The scenario of section 4.1: the reference trajectory and lumped disturbance of a design's
``[scenario]``, xd(t) = A*sin(2*pi*f*t + phi) + offset and d(t) = D*sin(2*pi*fd*(t + shift)) (section 4.1:
xd = 10 sin(20 pi t - pi/2) + 10, d = 5e5 sin(20 pi (t + 2))).  The reference's derivatives
are obtained by differentiation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import sympy as sp


T = sp.Symbol("t", real=True)


class Values(Protocol):
    """What the scenario's signals read: ``get("scenario.<key>")`` (a Design is one)."""

    def get(self, key: str) -> float: ...


def reference(design: Values) -> sp.Expr:
    g = design.get
    return g("scenario.xd_amplitude") * sp.sin(2 * sp.pi * g("scenario.xd_frequency") * T + g("scenario.xd_phase")) + g("scenario.xd_offset")


def disturbance(design: Values) -> sp.Expr:
    g = design.get
    return g("scenario.d_amplitude") * sp.sin(2 * sp.pi * g("scenario.d_frequency") * (T + g("scenario.d_time_shift")))


def reference_derivatives(design: Values) -> list[sp.Expr]:
    """[xd, xd', xd''] as expressions of t."""
    xd = reference(design)
    return [xd, sp.diff(xd, T), sp.diff(xd, T, 2)]


def numeric(exprs: list[sp.Expr]) -> Callable[[float], tuple[float, ...]]:
    """A fast float -> tuple function of t (math module)."""
    f = sp.lambdify(T, exprs, modules="math")
    return lambda t: tuple(f(t))


HALF_PI = sp.pi / 2


@dataclass(frozen=True)
class Sine:
    """One component A*sin(2*pi*f*t + phase): A [um], f [Hz], phase [rad] (SymPy number)."""

    amplitude: float
    frequency: float
    phase: sp.Expr = -HALF_PI


@dataclass(frozen=True)
class Signal:
    """A named reference: offset [um] plus sine components."""

    name: str
    title: str
    offset: float
    components: tuple[Sine, ...]

    def expr(self) -> sp.Expr:
        """x_d(t) as a SymPy expression of :data:`pt_codegen.model.signals.T`."""
        return sp.Float(self.offset) + sum(
            (sp.Float(c.amplitude) * sp.sin(2 * sp.pi * sp.Float(c.frequency) * T + c.phase) for c in self.components),
            sp.Integer(0),
        )

    def derivatives(self) -> list[sp.Expr]:
        """[x_d, x_d', x_d''], the derivatives by symbolic differentiation."""
        xd = self.expr()
        return [xd, sp.diff(xd, T), sp.diff(xd, T, 2)]

    def numeric(self):
        """A fast float function t -> (x_d, x_d', x_d'')."""
        return numeric(self.derivatives())

    def describe(self) -> str:
        """The definition as text, for the report."""
        terms = [f"{c.amplitude:g}*sin(2*pi*{c.frequency:g}*t {'-' if sp.sign(c.phase) < 0 else '+'} {sp.Abs(c.phase)})" for c in self.components]
        return f"{self.offset:g} + " + " + ".join(terms) + " [um]"


SIGNALS: dict[str, Signal] = {
    s.name: s
    for s in (
        Signal("sine5", "5 Hz sine", 10.0, (Sine(10.0, 5.0),)),
        Signal("sine20", "20 Hz sine", 10.0, (Sine(10.0, 20.0),)),
        Signal("composite", "composite signal", 10.0, (Sine(5.0, 5.0), Sine(3.0, 10.0), Sine(2.0, 20.0))),
    )
}
