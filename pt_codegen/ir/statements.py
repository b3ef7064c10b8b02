"""The intermediate representation every backend prints: one ordered list of typed statements.

A :class:`StepProgram` is the whole discrete step of one design: the C structs it reads and
writes (:class:`Field` lists), generation-time constants, and an ordered list of
:class:`Assignment` statements over SymPy expressions.  Emitters (C, Python, CasADi) only print
or translate this list; none of them knows the paper.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Iterator, Sequence, Union

import sympy as sp

from pt_codegen.core.names import is_c_identifier

#: Scalar C types a struct field may have, with the Python type used by the reference.
C_TYPES = ("double", "float", "int32_t", "uint32_t", "uint64_t")
#: The state field holding the verdict of the step's last parameter check (1: passed); see
#: pt_codegen.lowering.paramcheck.seen_fields.
SEEN_OK = "seen_ok"

@dataclass(frozen=True)
class Field:
    """One scalar member of a generated struct."""

    name: str
    ctype: str = "double"
    unit: str = ""
    doc: str = ""

    def __post_init__(self) -> None:
        if self.ctype not in C_TYPES:
            raise ValueError(f"field {self.name!r}: type {self.ctype!r} not in {C_TYPES}")
        if not is_c_identifier(self.name):
            raise ValueError(f"field name {self.name!r} is not a usable C identifier")


@dataclass(frozen=True)
class Assignment:
    """``target = expr``; ``comment`` points back to the paper (equation numbers)."""

    target: sp.Symbol
    expr: sp.Expr
    comment: str = ""


@dataclass(frozen=True)
class Branch:
    """``if cond: then else: orelse``.  Both arms assign every symbol of ``targets``; those are
    the only names of the arms that statements after the branch may use (the rest is local to
    its arm).  Printed as ``if``/``else`` in C and Python, so only the taken arm is computed."""

    cond: sp.Expr
    then: tuple
    orelse: tuple
    targets: tuple[sp.Symbol, ...]
    comment: str = ""


Statement = Union[Assignment, Branch]


def visit(body: Sequence[Statement]) -> Iterator[Statement]:
    """Every statement of ``body`` in printed order, a branch before its arms (then before
    else): the one walk over the tree that :func:`walk` and :func:`conditions` read."""
    for st in body:
        yield st
        if isinstance(st, Branch):
            yield from visit(st.then)
            yield from visit(st.orelse)


def transform(body: Sequence[Statement], assignment: Callable[[Assignment], Assignment],
              cond: Callable[[sp.Expr], sp.Expr] = lambda c: c) -> list[Statement]:
    """``body`` rebuilt with every assignment passed through ``assignment`` and every branch
    condition through ``cond``, the tree's shape and the branches' targets unchanged: the one
    visitor of the passes that rewrite statements in place (renaming, folding)."""
    out: list[Statement] = []
    for st in body:
        if isinstance(st, Branch):
            out.append(Branch(cond(st.cond), tuple(transform(st.then, assignment, cond)),
                              tuple(transform(st.orelse, assignment, cond)), st.targets, st.comment))
        else:
            out.append(assignment(st))
    return out


def walk(body: Sequence[Statement]) -> Iterator[Assignment]:
    """Every assignment of ``body`` in printed order (then-arm before else-arm)."""
    return (st for st in visit(body) if isinstance(st, Assignment))


def conditions(body: Sequence[Statement]) -> Iterator[sp.Expr]:
    """The condition of every branch of ``body``, outermost first."""
    return (st.cond for st in visit(body) if isinstance(st, Branch))


def free_symbols(body: Sequence[Statement]) -> set[sp.Symbol]:
    """Every symbol read by ``body`` (its own targets included)."""
    out: set[sp.Symbol] = set()
    for a in walk(body):
        out |= a.expr.free_symbols
    for c in conditions(body):
        out |= c.free_symbols
    return out


def inline(body: Sequence[Statement], env: dict | None = None) -> dict:
    """Symbol -> expression over the inputs, every statement substituted into the next; a
    branch target becomes ``Piecewise((then value, cond), (else value, True))``."""
    env = dict(env or {})
    for st in body:
        if isinstance(st, Branch):
            cond = st.cond.xreplace(env)
            a, b = inline(st.then, env), inline(st.orelse, env)
            for t in st.targets:
                env[t] = sp.Piecewise((a[t], cond), (b[t], True))
        else:
            env[st.target] = st.expr.xreplace(env)
    return env


def before_horizon(t_expr: sp.Expr, horizon: sp.Expr) -> sp.Expr:
    """The condition ``t_expr < horizon``; a horizon ``Max(a, b, ...)`` becomes
    ``t < a or t < b ...``: the same truth value for every input (NaN included: fmax ignores a
    NaN argument, and a comparison with NaN is false), without a call to fmax."""
    if isinstance(horizon, sp.Max):
        return sp.Or(*(sp.StrictLessThan(t_expr, a) for a in horizon.args))
    return sp.StrictLessThan(t_expr, horizon)


@dataclass(frozen=True)
class ConstArray:
    """A matrix or vector fixed at generation time (``Phi``, ``Bd``...), printed once as an array
    with one comment; ``values`` holds every entry (nested tuples, rows first), the folded 0s and
    1s included, so the printed array is the whole matrix."""

    name: str
    values: tuple
    comment: str = ""

    @property
    def shape(self) -> tuple[int, ...]:
        shape, v = [], self.values
        while isinstance(v, tuple):
            shape.append(len(v))
            v = v[0]
        return tuple(shape)


@dataclass(frozen=True)
class Constant:
    """A number fixed at generation time, printed once as a named constant, or as the entry
    ``index`` (0-based) of ``array`` when it belongs to one."""

    symbol: sp.Symbol
    value: float
    comment: str = ""
    array: ConstArray | None = None
    index: tuple = ()


@dataclass
class StepProgram:
    """Everything the emitters need for one design's step function.

    ``body`` is evaluated in order from the loaded inputs, parameters and state; ``outputs`` and
    ``next_state`` map struct field names to symbols defined in ``body`` (or loaded values).
    ``time_horizon`` is the expression of max(T1, T2): the sample counter stops once t reaches it.
    ``cache_fields`` are state fields that only memoize a pure function of other values (the
    zoh observer's gains for the last rho); a non-finite cached value makes the next estimate
    non-finite too, so they are left out of the finiteness check of the result.
    ``tick`` names the sample counter in ``state``, or is None for a step without one (no gain
    depends on time; ``time_horizon`` is then None too).
    ``time`` is t_k as an expression of the counter (Ts*tick when None); every backend takes t
    from it, so the phase tests and the counter's stop agree.  ``input_limits`` maps an input
    to the parameter bounding its magnitude (checked with the finiteness before any arithmetic).
    ``predict`` computes ``predict_state``: the state advanced by the observer's model alone
    (held command u_prev, no measurement), used on a rejected sample so the estimate keeps in
    step with the plant.
    """

    name: str
    state: list[Field]
    params: list[Field]
    inputs: list[Field]
    outputs: list[Field]
    constants: list[Constant]
    body: list[Statement]
    outputs_map: dict[str, sp.Symbol]
    next_state: dict[str, sp.Expr]
    discretization: str = ""
    tick: str | None = "tick"
    time_symbol: str = "t"
    time_horizon: sp.Expr | None = None
    u_field: str = "u"
    safe_outputs: dict[str, str] = field(default_factory=dict)
    param_defaults: dict[str, float] = field(default_factory=dict)
    state_init: dict[str, sp.Expr] = field(default_factory=dict)
    header_notes: list[str] = field(default_factory=list)
    cache_fields: tuple[str, ...] = ()
    time: sp.Expr | None = None
    input_limits: dict[str, str] = field(default_factory=dict)
    predict: list[Assignment] = field(default_factory=list)
    predict_state: dict[str, sp.Symbol] = field(default_factory=dict)
    precision: str = "double"
    #: The statements before the optimisation passes (reciprocal folding, CSE): ``body``,
    #: ``predict`` and the ``constants`` they read; CasADi's oracle evaluates these.
    source: dict = field(default_factory=dict)
    #: Relations every run-time parameter must satisfy (pt_codegen.lowering.paramcheck): init and
    #: <name>_check_params() reject params that break one (status BAD_PARAMS).
    param_rules: tuple = ()
    #: The subset of ``param_rules`` the step checks every sample: those over the parameters
    #: the step reads (not the initial estimate, which only init reads).
    step_param_rules: tuple = ()
    #: The step's parameter check cache (pt_codegen.lowering.paramcheck.seen_fields): parameter
    #: name -> the state field holding its last checked value; with any, the verdict is the state
    #: field SEEN_OK.  All of them are in ``cache_fields`` too (:meth:`check_cache`).
    seen_fields: dict[str, str] = field(default_factory=dict)

    def check_cache(self) -> tuple[str, ...]:
        """The state fields of the parameter check cache: the seen values and the verdict."""
        return (*self.seen_fields.values(), SEEN_OK) if self.seen_fields else ()

    def symbol(self, name: str) -> sp.Symbol:
        return sp.Symbol(name, real=True)

    def time_of_tick(self) -> sp.Expr:
        """t_k as an expression of the counter symbol."""
        if self.time is not None:
            return self.time
        return sp.Symbol("Ts", real=True) * sp.Symbol(self.tick, real=True)


class LetBuilder:
    """Collects named assignments in order and refuses duplicate or unsafe names."""

    def __init__(self, reserved: set[str] | None = None) -> None:
        self.body: list[Statement] = []
        self._names: set[str] = set(reserved or ())

    def let(self, name: str, expr: sp.Expr, comment: str = "") -> sp.Symbol:
        """Append ``name = expr`` and return the symbol that stands for it from now on."""
        if name in self._names:
            raise ValueError(f"statement name {name!r} defined twice")
        if not is_c_identifier(name):
            raise ValueError(f"statement name {name!r} is not a usable C identifier")
        self._names.add(name)
        sym = sp.Symbol(name, real=True)
        self.body.append(Assignment(sym, sp.sympify(expr), comment))
        return sym

    def branch(self, cond: sp.Expr, then: Callable[["LetBuilder"], None], orelse: Callable[["LetBuilder"], None],
               targets: Sequence[str], comment: str = "") -> list[sp.Symbol]:
        """Append a :class:`Branch`: ``then(arm)`` and ``orelse(arm)`` fill one arm each (with
        ``arm.let``) and must both let every name of ``targets``.  Returns the target symbols."""
        arms = []
        local: set[str] = set()
        for fill in (then, orelse):
            arm = LetBuilder(self._names)
            fill(arm)
            top = {str(a.target) for a in arm.body if isinstance(a, Assignment)}
            missing = [n for n in targets if n not in top]
            if missing:
                raise ValueError(f"branch arm does not define {', '.join(missing)}")
            local |= arm._names - self._names
            arms.append(tuple(arm.body))
        self._names |= local
        syms = [sp.Symbol(n, real=True) for n in targets]
        self.body.append(Branch(sp.sympify(cond), arms[0], arms[1], tuple(syms), comment))
        return syms


def drop_unused(body: Sequence[Statement], roots: list[sp.Expr]) -> list[Statement]:
    """The statements of ``body`` that ``roots`` (outputs, next state) need, in their order.

    A statement nothing reads would be an unused local in C (-Wunused-variable).  A branch is
    kept with the targets that are needed (each arm pruned to them), or dropped whole.
    """
    needed: set[sp.Symbol] = set()
    for r in roots:
        needed |= sp.sympify(r).free_symbols
    kept: list[Statement] = []
    for st in reversed(body):
        if isinstance(st, Branch):
            targets = tuple(t for t in st.targets if t in needed)
            if not targets:
                continue
            then, orelse = drop_unused(st.then, list(targets)), drop_unused(st.orelse, list(targets))
            kept.append(Branch(st.cond, tuple(then), tuple(orelse), targets, st.comment))
            needed |= st.cond.free_symbols | free_symbols(then) | free_symbols(orelse)
        elif st.target in needed:
            kept.append(st)
            needed |= st.expr.free_symbols
    return kept[::-1]


def common_subexpressions(body: Sequence[Statement], prefix: str = "tmp") -> list[Statement]:
    """Run SymPy's CSE over each straight run of statements (each arm of a branch on its own).

    Each temporary is placed right before the first statement that needs it, so the printed
    code reads top to bottom in the order of the paper's equations; temporaries are numbered in
    printed order.
    """
    taken = {str(s) for s in free_symbols(body)} | {str(a.target) for a in walk(body)}
    gen = (sp.Symbol(f"{prefix}{i}", real=True) for i in itertools.count() if f"{prefix}{i}" not in taken)
    out = _cse_block(list(body), gen)
    renames: dict[sp.Symbol, sp.Symbol] = {}
    for a in walk(out):
        if a.comment == "common subexpression":
            renames[a.target] = sp.Symbol(f"{prefix}{len(renames)}", real=True)
    return _rename(out, renames)


def _rename(body: Sequence[Statement], renames: dict) -> list[Statement]:
    return transform(body, lambda a: Assignment(renames.get(a.target, a.target), a.expr.xreplace(renames), a.comment),
                     lambda c: c.xreplace(renames))


def _cse_block(body: list[Statement], gen: Iterator[sp.Symbol]) -> list[Statement]:
    out: list[Statement] = []
    run: list[Assignment] = []
    for st in body:
        if isinstance(st, Branch):
            out += _cse_run(run, gen)
            run = []
            out.append(Branch(st.cond, tuple(_cse_block(list(st.then), gen)),
                              tuple(_cse_block(list(st.orelse), gen)), st.targets, st.comment))
        else:
            run.append(st)
    return out + _cse_run(run, gen)


def _cse_run(body: list[Assignment], gen: Iterator[sp.Symbol]) -> list[Assignment]:
    if not body:
        return []
    exprs = [a.expr for a in body]
    repl, reduced = sp.cse(exprs, symbols=gen, order="none", ignore=())
    # A temporary that only negates or copies one symbol helps nobody reading the code: inline it.
    trivial = {}
    kept = []
    for tmp, texpr in repl:
        texpr = texpr.xreplace(trivial)
        if texpr.is_Symbol or (texpr.is_Mul and len(texpr.args) == 2 and texpr.args[0] == -1 and texpr.args[1].is_Symbol):
            trivial[tmp] = texpr
        else:
            kept.append((tmp, texpr))
    reduced = [r.xreplace(trivial) for r in reduced]
    pending = kept
    out: list[Assignment] = []
    defined: set[sp.Symbol] = set()

    def needed(expr: sp.Expr) -> None:
        for sym in sorted(expr.free_symbols, key=str):
            for j, (tmp, texpr) in enumerate(pending):
                if tmp == sym and tmp not in defined:
                    needed(texpr)
                    defined.add(tmp)
                    out.append(Assignment(tmp, texpr, "common subexpression"))
                    break

    for a, r in zip(body, reduced):
        needed(r)
        out.append(Assignment(a.target, r, a.comment))
    return out


def fold_reciprocals(body: Sequence[Statement], constants: Sequence[Constant]) -> tuple[list[Statement], list[Constant]]:
    """Replace every division by a generation-time constant c (``c**-k``) by a multiplication
    with a new constant ``inv_c = 1/c`` (rounded once, at generation time).  Returns the new
    body and the constants it added."""
    present = free_symbols(body)
    powers = set()
    for a in walk(body):
        powers |= {p for p in a.expr.atoms(sp.Pow) if p.base in present and p.exp.is_Integer and p.exp < 0}
    new: list[Constant] = []
    mapping: dict[sp.Expr, sp.Expr] = {}
    for c in constants:
        ks = sorted(-int(p.exp) for p in powers if p.base == c.symbol)
        if not ks:
            continue
        inv = sp.Symbol(f"inv_{c.symbol}", real=True)
        if inv in present:
            raise ValueError(f"cannot fold 1/{c.symbol}: the name {inv} is taken")
        new.append(Constant(inv, 1.0 / c.value, f"1/{c.symbol}, folded at generation time"))
        for k in ks:
            mapping[c.symbol ** -k] = inv ** k
    if not mapping:
        return list(body), []

    return transform(body, lambda a: Assignment(a.target, a.expr.xreplace(mapping), a.comment),
                     lambda c: c.xreplace(mapping)), new
