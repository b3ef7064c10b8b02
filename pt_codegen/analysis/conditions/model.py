"""What a conditions report is made of: rows (:class:`Condition`) and the :class:`Report`.

A row is one of three kinds:

* ``condition``: a relation the design must satisfy for a guarantee (holds / fails / cannot be
  checked);
* ``bound``: a derived radius (a residual set), compared with a simulation when one is given;
* ``derivation``: a result derived from the symbolic design and compared with what the paper
  prints (agrees / differs); it says nothing about the design and never gates.

Rows with ``gating=False`` are shown for information (e.g. a discretization the design does not
use, or a simpler but more conservative form of a gating row); they do not set the exit status.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

HOLDS = "holds"
FAILS = "fails"
UNCHECKED = "cannot be checked"
AGREES = "agrees"
DIFFERS = "differs"

KINDS = ("condition", "bound", "derivation")


@dataclass(frozen=True)
class Condition:
    """One row of the report."""

    key: str  # stable identifier, e.g. "observer.routh_hurwitz.2"
    group: str  # section of the report
    title: str  # what it is, in words
    source: str  # where it comes from (paper equation, paper-notes, derived here)
    kind: str  # one of KINDS
    symbolic: sp.Basic | None  # its symbolic form (relational, expression or matrix)
    values: tuple[tuple[str, str], ...]  # the numbers for this design, already formatted
    status: str  # HOLDS, FAILS, UNCHECKED, AGREES, DIFFERS
    note: str = ""
    gating: bool = True

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"{self.key}: kind {self.kind!r} not in {KINDS}")
        allowed = (AGREES, DIFFERS) if self.kind == "derivation" else (HOLDS, FAILS, UNCHECKED)
        if self.status not in allowed:
            raise ValueError(f"{self.key}: status {self.status!r} not allowed for a {self.kind}")

    @property
    def blocks(self) -> bool:
        """True when this row makes the report fail (a gating condition or bound that fails)."""
        return self.gating and self.kind != "derivation" and self.status == FAILS

    def summary(self) -> str:
        """One line: title, numbers and note."""
        nums = ", ".join(f"{k} = {v}" for k, v in self.values)
        text = f"{self.title} [{self.source}]"
        if self.symbolic is not None and isinstance(self.symbolic, sp.core.relational.Relational):
            text += f": {sp.sstr(self.symbolic)}"
        if nums:
            text += f" ({nums})"
        if self.note:
            text += f"; {self.note}"
        return text


@dataclass(frozen=True)
class Report:
    """All rows for one design, in report order."""

    design_name: str
    scheme: str
    preset: str
    sources: tuple[str, ...]
    settings: tuple[tuple[str, str], ...]  # Ts, discretization, velocity, ...
    rows: tuple[Condition, ...]
    observations: tuple[str, ...] = field(default_factory=tuple)  # labels of the runs used

    @property
    def failing(self) -> list[Condition]:
        return [r for r in self.rows if r.blocks]

    @property
    def unchecked(self) -> list[Condition]:
        return [r for r in self.rows if r.gating and r.kind != "derivation" and r.status == UNCHECKED]

    @property
    def exit_status(self) -> int:
        """0 when every checkable gating row holds, 1 when one fails."""
        return 1 if self.failing else 0


def fmt(x: float, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, deterministic across platforms."""
    if x != x:  # nan
        return "nan"
    if x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def mstr(m: sp.Matrix) -> str:
    """A matrix on one line: [[a, b], [c, d]]."""
    return sp.sstr(m.tolist())


def status_of(ok: bool) -> str:
    return HOLDS if ok else FAILS


# --- display-only functions for symbolic forms (printed, never evaluated) ----------------------

def _power(tex: str, exp: str | None) -> str:
    return tex if exp is None else r"\left(" + tex + r"\right)^{" + exp + "}"


class Norm(sp.Function):
    """||X|| (spectral norm), for printing."""

    def _eval_is_extended_real(self):
        return True

    def _latex(self, printer, exp=None):
        return _power(r"\left\Vert " + printer._print(self.args[0]) + r"\right\Vert", exp)

    def _sympystr(self, printer):
        return "||" + printer._print(self.args[0]) + "||"


class LambdaMax(sp.Function):
    """Largest eigenvalue, for printing."""

    def _eval_is_extended_real(self):
        return True

    def _latex(self, printer, exp=None):
        return _power(r"\lambda_{\max}\left(" + printer._print(self.args[0]) + r"\right)", exp)

    def _sympystr(self, printer):
        return "lambda_max(" + printer._print(self.args[0]) + ")"


class LambdaMin(sp.Function):
    """Smallest eigenvalue, for printing."""

    def _eval_is_extended_real(self):
        return True

    def _latex(self, printer, exp=None):
        return _power(r"\lambda_{\min}\left(" + printer._print(self.args[0]) + r"\right)", exp)

    def _sympystr(self, printer):
        return "lambda_min(" + printer._print(self.args[0]) + ")"


class SpectralRadius(sp.Function):
    """Spectral radius, for printing."""

    def _eval_is_extended_real(self):
        return True

    def _latex(self, printer, exp=None):
        return _power(r"\varrho\left(" + printer._print(self.args[0]) + r"\right)", exp)

    def _sympystr(self, printer):
        return "spectral_radius(" + printer._print(self.args[0]) + ")"


class SupOver(sp.Function):
    """sup over a range given as text (second argument a Symbol naming it), for printing."""

    def _eval_is_extended_real(self):
        return True

    def _latex(self, printer, exp=None):
        where = str(self.args[1]).replace(">=", r"\geq").replace("<=", r"\leq")
        return _power(r"\sup_{" + where + "}" + printer._print(self.args[0]), exp)

    def _sympystr(self, printer):
        return "sup_{" + printer._print(self.args[1]) + "} " + printer._print(self.args[0])
