"""The two statement lists of the lowering, and the atoms they read.

*Step list* (:func:`pt_codegen.lowering.step.whole_step`): the whole step of one design as
structured statements over SymPy expressions: :class:`Let`, :class:`Declare`, :class:`Set`,
:class:`Store`, :class:`If`, :class:`Return` (the body's own :class:`~pt_codegen.ir.statements.Assignment`
and :class:`~pt_codegen.ir.statements.Branch` appear as :class:`Let` and :class:`If`).  It holds the
input checks, the body, the finiteness test, the safe outputs, the model-only prediction, the
write-back and the tick advance.  CasADi evaluates this list (the meaning).

*Op list* (:func:`pt_codegen.lowering.ops.lower`): the same statements with every expression
broken into single operations (:class:`Op`: one operator over atoms), explicit casts and
literals held as exact bits.  Evaluation order and rounding are decided there and nowhere
else; the C and Python printers print this list.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Iterator, Union

import sympy as sp

REAL_TYPES = ("double", "float")
#: The call of the step's out-of-line parameter check (a static function of the generated file,
#: called with the state and the parameters: ``recheck_params(st, p)``).
RECHECK = "recheck_params"
#: The rules over every parameter the step reads, printed once: a static function of the
#: generated file, ``step_params_ok(p)``, called by check_params and by the step's check.
STEP_PARAMS = "step_params_ok"
#: The arguments the generated file's own parameter checks take (C and Python alike).
OWN_ARGS = {RECHECK: "st, p", STEP_PARAMS: "p"}
#: The check cache's key: a static function of the generated file, ``same_bits(a, b)``.
SAME_BITS = "same_bits"
#: The generated file's public parameter check, called by init: ``<name>_check_params(p)`` in C,
#: ``check_params(p)`` in the reference; the op is the truth value "it returned OK".
CHECK_PARAMS = "check_params"
#: Prefix of the generated elementary functions, printed in the file (``ptc_tanh``).
HELPER_PREFIX = "ptc_"


def file_local(fn: str) -> bool:
    """A call of a function the generated file defines itself (C: ``fn``, Python: ``_fn``)."""
    return fn in (RECHECK, STEP_PARAMS, SAME_BITS) or fn.startswith(HELPER_PREFIX)
INT_TYPES = ("int32_t", "uint32_t", "uint64_t", "int")
#: ``bool`` is a truth value (C ``int``, Python ``bool``); ``status`` the step's return code.
TYPES = REAL_TYPES + INT_TYPES + ("bool",)


# ----------------------------------------------------------------------------- step list
@dataclass(frozen=True)
class All:
    """Conjunction of ``terms`` in the given order (SymPy's ``And`` would sort them)."""

    terms: tuple


@dataclass(frozen=True)
class Any_:
    """Disjunction of ``terms`` in the given order."""

    terms: tuple


@dataclass(frozen=True)
class Let:
    """``const ctype name = expr``: a named local, defined once."""

    name: str
    expr: object
    ctype: str
    comment: str = ""


@dataclass(frozen=True)
class Declare:
    """``ctype name`` (mutable; set by :class:`Set`), with an optional initial ``expr``."""

    name: str
    ctype: str
    expr: object = None
    comment: str = ""


@dataclass(frozen=True)
class Set:
    """``name = expr`` for a declared local."""

    name: str
    expr: object
    comment: str = ""


@dataclass(frozen=True)
class Store:
    """``struct->field = expr`` (``struct`` is ``st`` or ``out``)."""

    struct: str
    field: str
    expr: object
    ctype: str
    comment: str = ""


@dataclass(frozen=True)
class If:
    """``if cond { then } else { orelse }``."""

    cond: object
    then: tuple[StepStmt, ...]
    orelse: tuple[StepStmt, ...] = ()
    comment: str = ""


@dataclass(frozen=True)
class Return:
    """``return name``."""

    name: str


@dataclass(frozen=True)
class Comment:
    """A comment for the block that follows."""

    text: str


StepStmt = Union[Let, Declare, Set, Store, If, Return, Comment]


# ----------------------------------------------------------------------------- atoms
@dataclass(frozen=True)
class Var:
    """A local of the function."""

    name: str
    ctype: str


@dataclass(frozen=True)
class Lit:
    """A literal, held as its exact bits: ``bits`` is ``float.hex`` of the value (already
    rounded to ``ctype``) for reals, the decimal integer for integer types."""

    bits: str
    ctype: str

    @staticmethod
    def of(value, ctype: str) -> "Lit":
        if ctype in REAL_TYPES:
            v = float(value)
            if ctype == "float":
                v = to_float32(v)
            return Lit(v.hex(), ctype)
        if ctype == "bool":
            return Lit("1" if value else "0", ctype)
        return Lit(str(int(value)), ctype)

    @property
    def value(self):
        if self.ctype in REAL_TYPES:
            return float.fromhex(self.bits)
        return int(self.bits)


@dataclass(frozen=True)
class Load:
    """A struct member read in place (``p->k1``, ``st->gain_L1``, ``in->y``)."""

    struct: str
    field: str
    ctype: str


@dataclass(frozen=True)
class Const:
    """A named generation-time constant (``static const``); the entry ``index`` of the array
    ``array`` when it belongs to one (``Phi_12`` is ``Phi[0][1]``)."""

    name: str
    ctype: str
    array: str = ""
    index: tuple = ()


@dataclass(frozen=True)
class Status:
    """A status code by name: ``OK``, ``BAD_INPUT``, ``BAD_RESULT``."""

    name: str
    ctype: str = "int"


Atom = Union[Var, Lit, Load, Const, Status]

#: Operators of :class:`Op`.  Arithmetic on one type; ``cast`` converts its single argument to
#: the Op's type; ``call`` applies ``fn`` (a <math.h> name without the float suffix);
#: ``select`` is ``args[0] ? args[1] : args[2]`` (all three already computed: pure).
ARITH = ("add", "sub", "mul", "div")
COMPARE = ("lt", "le", "gt", "ge", "eq", "ne")
LOGIC = ("and", "or")
OPS = ARITH + COMPARE + LOGIC + ("neg", "not", "cast", "call", "select", "copy")


# ----------------------------------------------------------------------------- op list
@dataclass(frozen=True)
class Op:
    """``const ctype target = op(args)``: one operation.  ``named`` marks a statement of the
    design (kept as a named local, with its ``comment``); an unnamed one is a temporary that a
    printer may print nested into its only use."""

    target: str
    ctype: str
    op: str
    args: tuple[Atom, ...]
    fn: str = ""
    named: bool = False
    comment: str = ""


@dataclass(frozen=True)
class LDeclare:
    """``ctype name [= init]`` (mutable)."""

    name: str
    ctype: str
    init: object = None
    comment: str = ""


@dataclass(frozen=True)
class LSet:
    """``name = atom``."""

    name: str
    value: object
    comment: str = ""


@dataclass(frozen=True)
class LStore:
    """``struct->field = atom``."""

    struct: str
    field: str
    value: object
    comment: str = ""


@dataclass(frozen=True)
class LIf:
    """``if (cond atom) { then } else { orelse }``."""

    cond: Atom
    then: tuple[LStmt, ...]
    orelse: tuple[LStmt, ...] = ()
    comment: str = ""


@dataclass(frozen=True)
class LReturn:
    value: object


LStmt = Union[Op, LDeclare, LSet, LStore, LIf, LReturn, Comment]


@dataclass
class Function:
    """One lowered function: ``init`` or ``step``."""

    name: str
    body: list


# ----------------------------------------------------------------------------- float32
_F32 = struct.Struct("<f")


def to_float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (as C's ``(float)`` conversion), as a Python float."""
    try:
        return _F32.unpack(_F32.pack(value))[0]
    except OverflowError:  # older Pythons refuse to pack what rounds to inf
        return math.copysign(math.inf, value)


def is_bool_expr(expr) -> bool:
    """A truth value: relations, logic and :class:`All`/:class:`Any_`, not a bare Symbol."""
    if isinstance(expr, (All, Any_)):
        return True
    if isinstance(expr, sp.Symbol):
        return False
    return isinstance(expr, (sp.logic.boolalg.Boolean, sp.core.relational.Relational))


def atoms_read(st) -> Iterator:
    """The atoms a statement reads (not those of nested blocks)."""
    if isinstance(st, Op):
        yield from st.args
    elif isinstance(st, LDeclare):
        if st.init is not None:
            yield st.init
    elif isinstance(st, (LSet, LStore)):
        yield st.value
    elif isinstance(st, LIf):
        yield st.cond
    elif isinstance(st, LReturn):
        yield st.value
