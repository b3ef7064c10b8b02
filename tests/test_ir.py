"""The statement list's structure: branches, their scopes, folded reciprocals, the horizon test."""
from __future__ import annotations

import math

import pytest
import sympy as sp

from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.ir.statements import (Assignment, Branch, Constant, LetBuilder, before_horizon, common_subexpressions,
                           fold_reciprocals, inline, walk)
from printing_helpers import print_both


def _check_scopes(body, visible: set[str]) -> None:
    """Every statement reads only names visible at its place: inputs, earlier statements of its
    own block or an enclosing one, and the targets of earlier branches (never an arm's locals)."""
    visible = set(visible)
    for st in body:
        if isinstance(st, Branch):
            assert {str(s) for s in st.cond.free_symbols} <= visible, st.cond
            for arm in (st.then, st.orelse):
                _check_scopes(arm, visible)
                assert {str(t) for t in st.targets} <= {str(a.target) for a in arm if isinstance(a, Assignment)}
            visible |= {str(t) for t in st.targets}
        else:
            missing = {str(s) for s in st.expr.free_symbols} - visible
            assert not missing, f"{st.target} reads {missing} outside their scope"
            visible.add(str(st.target))


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
@pytest.mark.parametrize("method", ["zoh", "rk4", "euler"])
def test_statements_read_only_names_in_scope(preset, method):
    """In the generated step (with its phase branch and, for zoh, the gain-cache branch), no
    statement reads a name local to a branch arm from outside that arm, nor one defined later:
    C would not compile it, and Python would read a stale value.  Exact structural check."""
    prog = build_step(load_design("pteso_ptsmc", preset), method)
    inputs = {f.name for f in prog.inputs + prog.state + prog.params} | {str(c.symbol) for c in prog.constants}
    _check_scopes(prog.body, inputs)
    assert any(isinstance(st, Branch) for st in prog.body)
    defined = {str(a.target) for a in walk(prog.body)}
    for v in list(prog.next_state.values()) + list(prog.outputs_map.values()):
        assert str(v) in defined | inputs


def test_cse_runs_per_arm_and_numbers_temporaries_in_print_order():
    """A subexpression repeated inside one arm becomes a temporary of that arm; temporaries are
    tmp0, tmp1, ... in printed order over both arms; inlining gives back the original values."""
    x, y, c = sp.symbols("x y c", real=True)
    lb = LetBuilder({"x", "y", "c"})
    a = lb.let("a", (x + y) ** 2 + sp.exp(x + y))

    def then(arm):
        arm.let("r", sp.cos(a * c) + sp.sin(a * c))

    def orelse(arm):
        arm.let("r", sp.exp(a * x) * sp.exp(a * x) + sp.exp(a * x))

    (r,) = lb.branch(x > y, then, orelse, ["r"])
    lb.let("w", 2 * r)
    body = common_subexpressions(lb.body)
    names = [str(s.target) for s in walk(body) if s.comment == "common subexpression"]
    assert names == [f"tmp{i}" for i in range(len(names))] and len(names) == 3
    br = next(s for s in body if isinstance(s, Branch))
    assert {str(s.target) for s in br.then} >= {"tmp1"} and {str(s.target) for s in br.orelse} >= {"tmp2"}
    env = inline(body)
    expect = 2 * sp.Piecewise((sp.cos(((x + y) ** 2 + sp.exp(x + y)) * c) + sp.sin(((x + y) ** 2 + sp.exp(x + y)) * c), x > y),
                              (sp.exp(((x + y) ** 2 + sp.exp(x + y)) * x) ** 2 + sp.exp(((x + y) ** 2 + sp.exp(x + y)) * x), True))
    for vals in ({x: 2, y: 1, c: sp.Rational(1, 3)}, {x: 0, y: 1, c: 5}):
        assert sp.simplify((env[sp.Symbol("w", real=True)] - expect).subs(vals)) == 0


def test_branch_arms_must_define_every_target():
    """A branch whose arm forgets a target is refused at build time."""
    lb = LetBuilder()
    with pytest.raises(ValueError, match="does not define r"):
        lb.branch(sp.Symbol("x") > 0, lambda arm: arm.let("r", 1), lambda arm: arm.let("q", 2), ["r"])


def test_fold_reciprocals_multiplies_by_a_constant_folded_once():
    """a/c and b/c**2 with c a generation-time constant become a*inv_c and b*inv_c**2, inv_c the
    double nearest 1/c; other divisions stay."""
    a, b, c, k = sp.symbols("a b c k", real=True)
    body = [Assignment(sp.Symbol("p", real=True), a / c), Assignment(sp.Symbol("q", real=True), b / c**2 + a / k)]
    new, consts = fold_reciprocals(body, [Constant(c, 3.0)])
    inv = sp.Symbol("inv_c", real=True)
    assert [(str(x.symbol), x.value) for x in consts] == [("inv_c", 1.0 / 3.0)]
    assert new[0].expr == a * inv and new[1].expr == b * inv**2 + a / k


def test_horizon_test_equals_fmax_form_nan_included():
    """`t < a or t < b` (printed) has the truth value of `t < fmax(a, b)` for every combination of
    ordinary numbers, equal values and NaN (fmax ignores a NaN argument): exact."""
    t, a, b = sp.symbols("t a b", real=True)
    text = print_both(before_horizon(t, sp.Max(a, b)), ["t", "a", "b"])[1]

    def fmax(x, y):
        return y if x != x else x if y != y else max(x, y)

    values = [-1.0, 0.0, 0.5, 1.0, math.inf, math.nan]
    for tv in values[:-1]:
        for av in values:
            for bv in values:
                got = eval(text, {"t": tv, "a": av, "b": bv})  # noqa: S307 (our own printed test)
                assert got == (tv < fmax(av, bv)), (tv, av, bv, text)


def test_printers_read_struct_members_in_place():
    """Parameters and cached state are read where they are used (p->k1, st->gain_L1 in C;
    p.k1, st.gain_L1 in Python, rounded by _f in single precision: the C member is a float)."""
    from pt_codegen.lowering.nodes import Load

    k1, s, g = sp.symbols("k1 s gain_L1", real=True)
    env = {"k1": Load("p", "k1", "double"), "gain_L1": Load("st", "gain_L1", "double")}
    c, py = print_both(k1 * s - g, ["s"], env)
    assert c.endswith("p->k1 * s - st->gain_L1") and py.endswith("p.k1 * s - st.gain_L1")
    env32 = {"k1": Load("p", "k1", "float")}
    assert print_both(k1 * s, ["s"], env32, single=True)[1].endswith("_f(_f(p.k1) * s)")
