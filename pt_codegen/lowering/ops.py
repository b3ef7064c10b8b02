"""The final lowering: step-list expressions (SymPy) to single-operation statements.

This is the only place where evaluation order and rounding are decided:

* a sum is folded left to right over SymPy's printed term order, its first positive term moved
  to the front (``-xd + y`` becomes ``y - xd``, ``-a - b + c`` becomes ``c - a - b``), negative
  terms are subtracted;
* a product is folded left to right over its factors, factors with a negative exponent form
  one denominator (``a*b/(c*d)``), an integer power up to 4 is a product (never ``pow``);
* an integer operand of a real operation is converted by an explicit ``cast``; an integer sum
  wanted as a real is computed in the real type (``(double)tick + 1.0``: no wrap);
* every literal is rounded once to its type and held as its exact bits (``float.hex``);
* ``Piecewise`` and ``sign`` become ``select`` over values computed before it (pure
  operations: a printer may nest them into a conditional expression).

``expand_call(name, args, ctype) -> list[Op] | None`` (optional) may replace a call by a
sequence of operations (for example a float32 ``tanhf`` built from + - * /): it returns the
ops, whose ``target`` names are local to the sequence and renamed here to fresh temporaries,
the last op's result standing for the call; ``None`` keeps the call.
"""
from __future__ import annotations

from typing import Callable, Sequence

import sympy as sp
from sympy.codegen.cfunctions import expm1

from pt_codegen.lowering.nodes import (CHECK_PARAMS, RECHECK, SAME_BITS, STEP_PARAMS, All, Any_, Comment, Const, Declare, If, LDeclare, LIf, Let, Lit, Load, LReturn, LSet,
                    LStore, Op, INT_TYPES, REAL_TYPES, Return, Set, Status, Store, Var, is_bool_expr)

ExpandCall = Callable[[str, tuple, str], "list[Op] | None"]


class IsFinite(sp.Function):
    """isfinite(x): a truth value (the C99 macro)."""

    is_Boolean = True
    nargs = 1


class SameBits(sp.Function):
    """a and b have the same bits (the parameter check cache's key: +0 and -0 differ, a NaN
    equals itself bit for bit).  A truth value; printed as a comparison of the two values' bits (C) and a
    comparison of their packed bytes (Python)."""

    is_Boolean = True
    nargs = 2


class RecheckParams(sp.Function):
    """The step's parameter check run out of line (:func:`pt_codegen.lowering.step.recheck_list`):
    stores p's values and the verdict in the state's check cache, returns the verdict."""

    is_Boolean = True
    nargs = 0


class StepParamsOk(sp.Function):
    """The rules over every parameter the step reads hold for p: a truth value, the call of
    the file's one function that prints them (:func:`pt_codegen.lowering.step.step_check_list`)."""

    is_Boolean = True
    nargs = 0


class CheckParams(sp.Function):
    """The generated file's own check_params(p) returned OK: a truth value (init's parameter
    check, so that every rule is printed once, in check_params)."""

    is_Boolean = True
    nargs = 0


_REL = {"<": "lt", "<=": "le", ">": "gt", ">=": "ge", "==": "eq", "!=": "ne"}
_CALLS = {sp.tanh: "tanh", sp.exp: "exp", expm1: "expm1", sp.cos: "cos", sp.sin: "sin", sp.log: "log", sp.atan: "atan"}


class Lowerer:
    """Lowers step-list statements in order; ``env`` maps every free symbol's name to an atom."""

    def __init__(self, env: dict, real: str, expand_call: ExpandCall | None = None,
                 natural_order: bool = True) -> None:
        """``natural_order``: a sum's first positive term leads (the generated step); False keeps
        SymPy's printed term order, for code that must round as a lambdified twin does."""
        self.env = dict(env)
        self.natural_order = natural_order
        self.real = real
        self.expand_call = expand_call
        self.count = 0
        self.block: list = []

    # ------------------------------------------------------------------ statements
    def lower(self, stmts: Sequence) -> list:
        """The op list of ``stmts`` (a new block)."""
        outer, self.block = self.block, []
        try:
            for st in stmts:
                self._stmt(st)
            return self.block
        finally:
            self.block = outer

    def _stmt(self, st) -> None:
        if isinstance(st, Let):
            atom = self.expr(st.expr, st.ctype)
            last = self.block[-1] if self.block else None
            if isinstance(atom, Var) and isinstance(last, Op) and last.target == atom.name and not last.named:
                self.block[-1] = Op(st.name, st.ctype, last.op, last.args, last.fn, True, st.comment)
            else:
                self.block.append(Op(st.name, st.ctype, "copy", (self._convert(atom, st.ctype),), "", True, st.comment))
            self.env[st.name] = Var(st.name, st.ctype)
        elif isinstance(st, Declare):
            init = None if st.expr is None else self._convert(self.expr(st.expr, st.ctype), st.ctype)
            self.block.append(LDeclare(st.name, st.ctype, init, st.comment))
            self.env[st.name] = Var(st.name, st.ctype)
        elif isinstance(st, Set):
            ctype = self.env[st.name].ctype
            self.block.append(LSet(st.name, self._convert(self.expr(st.expr, ctype), ctype), st.comment))
        elif isinstance(st, Store):
            self.block.append(LStore(st.struct, st.field, self._convert(self.expr(st.expr, st.ctype), st.ctype), st.comment))
        elif isinstance(st, If):
            cond = self.expr(st.cond, "bool")
            saved = dict(self.env)
            then = self.lower(st.then)
            self.env = dict(saved)
            orelse = self.lower(st.orelse)
            self.env = saved
            self.block.append(LIf(cond, tuple(then), tuple(orelse), st.comment))
        elif isinstance(st, Return):
            self.block.append(LReturn(self.env[st.name]))
        elif isinstance(st, Comment):
            self.block.append(st)
        else:
            raise TypeError(f"cannot lower statement {st!r}")

    # ------------------------------------------------------------------ expressions
    def emit(self, op: str, args: tuple, ctype: str, fn: str = "") -> Var:
        """Append one operation on a fresh temporary; returns the temporary."""
        self.count += 1
        name = f"_t{self.count}"
        self.block.append(Op(name, ctype, op, tuple(args), fn))
        return Var(name, ctype)

    def type_of(self, e) -> str:
        """The type an arithmetic expression is computed in: an integer type when every symbol
        it reads is of that type and it holds no float, else the real type."""
        if isinstance(e, (Var, Lit, Load, Const, Status)):
            return e.ctype
        if is_bool_expr(e):
            return "bool"
        e = sp.sympify(e)
        if e.is_Number:
            return ""  # a literal takes the type of its context
        syms = e.free_symbols
        kinds = {self.env[str(s)].ctype for s in syms}
        if kinds and not (kinds & set(REAL_TYPES)) and not e.atoms(sp.Float) and len(kinds) == 1:
            return kinds.pop()
        return self.real

    def _convert(self, atom, ctype: str):
        """``atom`` as a value of ``ctype``: an explicit cast of an integer to a real."""
        if ctype in REAL_TYPES and atom.ctype not in REAL_TYPES:
            if isinstance(atom, Lit):
                return Lit.of(atom.value, ctype)
            return self.emit("cast", (atom,), ctype)
        return atom

    def expr(self, e, want: str | None = None):
        """Lower ``e``; returns the atom holding its value (of type ``want`` for a literal)."""
        if isinstance(e, (Var, Lit, Load, Const, Status)):
            return e
        if isinstance(e, (All, Any_)):
            return self._fold("and" if isinstance(e, All) else "or", [self.expr(t, "bool") for t in e.terms], "bool")
        e = sp.sympify(e)
        if e.is_Symbol:
            return self.env[e.name]
        if e is sp.true or e is sp.false:
            return Lit.of(e is sp.true, "bool")
        if e.is_Number:
            ctype = want if want and want != "bool" else self.real
            return Lit.of(float(e) if ctype in REAL_TYPES else int(e), ctype)
        if e.is_Add:
            if want in REAL_TYPES and self.type_of(e) in INT_TYPES:
                # an integer sum wanted as a real is computed in the real type: C's wrap (or
                # overflow) is never part of a real value (t_k+1 = ((double)tick + 1)*Ts, also
                # at tick = UINT32_MAX)
                return self._add(e, want)
            return self._add(e)
        if e.is_Mul:
            return self._mul(e)
        if e.is_Pow:
            return self._pow(e)
        return self._other(e)

    def _operand(self, e, ctype: str):
        return self._convert(self.expr(e, ctype), ctype)

    def _fold(self, op: str, atoms: list, ctype: str):
        acc = atoms[0]
        for a in atoms[1:]:
            acc = self.emit(op, (acc, a), ctype)
        return acc

    def _add(self, e, ctype: str | None = None):
        ctype = ctype or self.type_of(e)
        terms = list(e.as_ordered_terms())
        neg = [t.could_extract_minus_sign() for t in terms]
        first = next((i for i, n in enumerate(neg) if not n), 0)
        if first and self.natural_order:  # natural order: the first positive term leads (y - xd, not -xd + y)
            terms.insert(0, terms.pop(first))
            neg.insert(0, neg.pop(first))
        acc = self._operand(-terms[0] if neg[0] else terms[0], ctype)
        if neg[0]:
            acc = self.emit("neg", (acc,), ctype)
        for t, n in zip(terms[1:], neg[1:]):
            acc = self.emit("sub" if n else "add", (acc, self._operand(-t if n else t, ctype)), ctype)
        return acc

    def _mul(self, e):
        ctype = self.type_of(e)
        factors = list(e.as_ordered_factors())
        negate = False
        if factors[0].is_Number:
            c = factors[0]
            if c == -1:
                negate, factors = True, factors[1:]
            elif c == 1:
                factors = factors[1:]
        num, den = [], []
        for f in factors:
            if f.is_Pow and f.exp.is_Number and f.exp < 0:
                den.append(f.base if f.exp == -1 else sp.Pow(f.base, -f.exp, evaluate=False))
            elif f.is_Rational and not f.is_Integer and f.p == 1 and ctype not in REAL_TYPES:
                den.append(sp.Integer(f.q))
            else:
                num.append(f)
        top = self._fold("mul", [self._operand(f, ctype) for f in num], ctype) if num else Lit.of(1, ctype)
        if den:
            top = self.emit("div", (top, self._fold("mul", [self._operand(f, ctype) for f in den], ctype)), ctype)
        return self.emit("neg", (top,), ctype) if negate else top

    def _pow(self, e):
        ctype = self.real
        base, ex = e.base, e.exp
        if ex.is_Integer and 1 <= abs(int(ex)) <= 4:
            b = self._operand(base, ctype)
            prod = self._fold("mul", [b] * abs(int(ex)), ctype)
            return prod if int(ex) > 0 else self.emit("div", (Lit.of(1, ctype), prod), ctype)
        if ex == sp.S.Half:
            return self._call("sqrt", (self._operand(base, ctype),), ctype)
        return self._call("pow", (self._operand(base, ctype), self._operand(ex, ctype)), ctype)

    def _call(self, fn: str, args: tuple, ctype: str):
        if self.expand_call is not None:
            ops = self.expand_call(fn, args, ctype)
            if ops is not None:
                return self._splice(ops)
        return self.emit("call", args, ctype, fn)

    def _splice(self, ops: list):
        """Append an expanded call's ops under fresh names; the last op's result is the value."""
        names: dict[str, Var] = {}
        res = None
        for op in ops:
            args = tuple(names.get(a.name, a) if isinstance(a, Var) else a for a in op.args)
            res = self.emit(op.op, args, op.ctype, op.fn)
            if op.named:  # a value the sequence rounds to its type: kept a named local (an assignment)
                self.block[-1] = Op(res.name, op.ctype, op.op, args, op.fn, True, op.comment)
            names[op.target] = res
        if res is None:
            raise ValueError("expand_call returned no operations")
        return res

    def _min_max(self, is_max: bool, a, b, ctype: str):
        """max(a, b) / min(a, b) as two comparisons and a select: ``b`` if it is strictly
        beyond ``a`` or NaN (``b != b``), else ``a``.  A NaN operand gives NaN (unlike C's
        fmax/fmin, which ignore it): a command limit Min(Max(u, u_min), u_max) then passes a NaN
        command on to the result check, which rejects the sample, where fmax would turn it into
        u_min with status OK.  Inline: no library call, the same bits in C and Python."""
        beyond = self.emit("lt", (a, b) if is_max else (b, a), "bool")
        b_nan = self.emit("ne", (b, b), "bool")
        return self.emit("select", (self.emit("or", (beyond, b_nan), "bool"), b, a), ctype)

    def _other(self, e):
        real = self.real
        if isinstance(e, IsFinite):
            return self.emit("call", (self._operand(e.args[0], real),), "bool", "isfinite")
        if isinstance(e, SameBits):
            return self.emit("call", tuple(self._operand(a, real) for a in e.args), "bool", SAME_BITS)
        if isinstance(e, RecheckParams):
            return self.emit("call", (), "bool", RECHECK)
        if isinstance(e, StepParamsOk):
            return self.emit("call", (), "bool", STEP_PARAMS)
        if isinstance(e, CheckParams):
            return self.emit("call", (), "bool", CHECK_PARAMS)
        for cls, fn in _CALLS.items():
            if isinstance(e, cls):
                return self._call(fn, tuple(self._operand(a, real) for a in e.args), real)
        if isinstance(e, sp.Abs):
            return self.emit("call", (self._operand(e.args[0], real),), real, "fabs")
        if isinstance(e, (sp.Min, sp.Max)):
            a = e.args[0]
            b = e.args[1] if len(e.args) == 2 else type(e)(*e.args[1:])
            return self._min_max(isinstance(e, sp.Max), self._operand(a, real), self._operand(b, real), real)
        if isinstance(e, sp.sign):
            a = self._operand(e.args[0], real)
            zero = Lit.of(0, real)
            inner = self.emit("select", (self.emit("lt", (a, zero), "bool"), Lit.of(-1, real), zero), real)
            return self.emit("select", (self.emit("gt", (a, zero), "bool"), Lit.of(1, real), inner), real)
        if isinstance(e, sp.Piecewise):
            *pairs, (last, cond_last) = e.args
            if cond_last != sp.true:
                raise ValueError("Piecewise without a default branch")
            ctype = "bool" if is_bool_expr(last) else real
            vals = []
            for value, cond in pairs:
                vals.append((self.expr(cond, "bool"), self._operand(value, ctype)))
            acc = self._operand(last, ctype)
            for c, v in reversed(vals):
                acc = self.emit("select", (c, v, acc), ctype)
            return acc
        if isinstance(e, sp.core.relational.Relational):
            lt, rt = self.type_of(e.lhs), self.type_of(e.rhs)
            ctype = lt if lt == rt or not rt else rt if not lt else real
            ctype = ctype or real
            return self.emit(_REL[e.rel_op], (self._operand(e.lhs, ctype), self._operand(e.rhs, ctype)), "bool")
        if isinstance(e, (sp.And, sp.Or)):
            return self._fold("and" if isinstance(e, sp.And) else "or", [self.expr(a, "bool") for a in e.args], "bool")
        if isinstance(e, sp.Not):
            return self.emit("not", (self.expr(e.args[0], "bool"),), "bool")
        raise ValueError(f"no lowering of {type(e).__name__} in {e}")
