"""The planted defects of the mutation suite (:mod:`tools.mutation.harness`).

``edits`` are (file, exact old text, new text); for a generator mutant the file is a path in the
package, for an emitted mutant a path under the copied design folders.
"""
from __future__ import annotations

from dataclasses import dataclass

#: Designs a generator mutant is verified on: the paper's design in double and in float32.
BOTH = (("pteso_ptsmc", "sim-a", "double"), ("pteso_ptsmc", "sim-a", "single"))
#: The explicit law (26), whose command divides by b0 (the implicit law does not).
EXPLICIT = (("pteso_ptsmc", "sim-a", "double", {"design__controller": "explicit"}), ("spteso_ptnsmc", "sim-a", "double"))
SIM_A = "pteso_ptsmc_sim_a"
SIM_A_F32 = "pteso_ptsmc_sim_a_f32"


@dataclass(frozen=True)
class Mutant:
    name: str
    kind: str  # "generator" or "emitted"
    area: str
    what: str
    edits: tuple
    designs: tuple = BOTH
    check: str = "verify"  # or "fast-math", or "pytest:<test id>" (run in the mutated copy)
    why: str = ""  # why it may survive (an equivalent mutant), shown for survivors


#: Why dropping xh3_next from the result check is an equivalent mutant since the default law's d_hat'
#: bias (design.bias = dhat_rate).
XH3_IN_U = ("equivalent since the default law's d_hat' bias (design.bias = dhat_rate): xh3_next enters u_raw through "
            "(xh3_next - xh3)/Ts, so a non-finite xh3_next makes u_raw non-finite (sim-a has no command limit to clamp "
            "it) and the sample is rejected anyway")


def _g(name, area, what, path, old, new, designs=BOTH, check="verify", why=""):
    return Mutant(name, "generator", area, what, ((path, old, new),), designs, check, why)


def _e(name, what, edits=(), designs=(SIM_A,), why=""):
    return Mutant(name, "emitted", "emitted files", what, tuple(edits), designs, "verify", why)


#: How the search for a step that reaches the template helpers' special cases was made (issue 10,
#: session 9): the reference of each of 73 generated designs (every scheme x discretization x
#: controller x delay x precision of test_verify's variants, the committed designs, the tests'
#: own) run with and without the mutant from the same state, 1.2 M steps: valid parameters
#: retuned to extremes and to their range ends, states up to the largest number, every counter
#: value, inputs at and inside their bounds; status, outputs and next state compared bit for bit.
FUZZ = ("a differential fuzz of the reference with and without the mutant over 73 generated designs "
        "(1.2 M steps: parameters at extremes and range ends, states up to the largest number, any "
        "counter, inputs at their bounds) reached no such call and no difference")
DIV_WHY = (
    "verify cannot see it: no step of any design divides a nonzero number by zero. The divisors "
    "printed in any variant are: parameters checked >= 1e-30 (mu1, mu2, k0, k4, k6, zeta1, zeta2); "
    "T + mu - t under T > t (a float sum with mu > 0 is >= T; two unequal floats never differ by 0); "
    "the RK4 points (T1 + mu1 - t) - Ts/2 or - Ts under T1 > t + Ts/2 or t + Ts (0 needs "
    "fl(T1 + mu1 - t) = Ts/2 or Ts: impossible at t = 0, and for t >= Ts the subtraction is exact "
    "by Sterbenz, so t + Ts >= T1); 1 + h k1 + (>= 0), 1 + Ts k Theta and 1 + e^(2x) of the "
    "generated tanh (>= 1); s_gain = Bd . sigma (>= Bd_2 Gamma2 > 0 with Gamma2 >= 1/(T2 + mu2), "
    "T2 <= (2^32-1) Ts: >= 3e-45 even in float32); the cubic's Newton derivative (>= Gam_12 zeta2 "
    "> 0); T/(T - t) and T2/(T2 - t)^2 only under T < Theta_max (T - t), so T - t > T/1e30; Ts "
    "and rate (constants). " + FUZZ + ". The helper's unit test compares _div with C's division")

C_PRINTER = "pt_codegen/backends/c/printer.py"
PY_PRINTER = "pt_codegen/backends/python/printer.py"
PRINTING = "pt_codegen/backends/printing.py"
OPS = "pt_codegen/lowering/ops.py"
STEP = "pt_codegen/lowering/step.py"
IR = "pt_codegen/ir/statements.py"
C_TPL = "templates/c/step.c.j2"
H_TPL = "templates/c/step.h.j2"
PY_TPL = "templates/python/ref.py.j2"
HELPERS = "tests/test_reference_helpers.py"

MUTANTS = [
    # --- printers
    _g("c-sub-printed-as-add", "C printer", "a subtraction printed as `+`", C_PRINTER, '"sub": "-",', '"sub": "+",'),
    _g("c-select-arms-swapped", "C printer", "a conditional's arms swapped", C_PRINTER,
       'return f"(({c}) ? ({a}) : ({b}))"', 'return f"(({c}) ? ({b}) : ({a}))"'),
    _g("c-literal-off", "C printer", "literals printed 2^-30 off", "pt_codegen/backends/c/literals.py",
       "    text = repr(value)\n", "    text = repr(value + value * 2.0**-30)\n"),
    _g("c-cast-dropped", "C printer", "the explicit cast of the counter left out (implicit conversion)", C_PRINTER,
       """return f"(({c_type(op.ctype)}){self.wrap(args[0], PREC['atom'])})", PREC["atom"]""",
       'return self.expr(args[0])',
       why="in double the implicit uint32-to-double conversion is the cast itself (exact); in float32 "
           "-Wconversion refuses it"),
    _g("c-float-suffix-dropped", "C printer", "float32 libm calls without the `f` suffix", C_PRINTER,
       'fn = op.fn + ("f" if self.single and op.fn in _SUFFIXED else "")', "fn = op.fn"),
    _g("py-mul-printed-as-add", "Python printer", "a product printed as `+`", PY_PRINTER, '"mul": "*",', '"mul": "+",'),
    _g("py-no-float32-rounding", "Python printer", "float32 + - * not rounded to float32", PY_PRINTER,
       "        if self.single and ctype in _REAL:\n", "        if False:\n"),
    _g("py-division-operands-swapped", "Python printer", "a/b printed as b/a", PY_PRINTER,
       'text = f"_div({self.expr(a)[0]}, {self.expr(b)[0]})"', 'text = f"_div({self.expr(b)[0]}, {self.expr(a)[0]})"'),
    _g("py-members-not-rounded", "Python printer", "float32 struct members read without rounding", PY_PRINTER,
       "            if self.single and a.ctype in _REAL:  # the C struct member is a float\n",
       "            if False:\n"),
    _g("c-array-index-reversed", "C printer", "an array entry read with its indices reversed (Phi[j][i])", C_PRINTER,
       'return a.array + "".join(f"[{i}]" for i in a.index), PREC["atom"]',
       'return a.array + "".join(f"[{i}]" for i in reversed(a.index)), PREC["atom"]'),
    _g("comment-repeated-per-line", "both printers", "a comment repeated on every line of its run", PRINTING,
       "if text in SILENT or text == last[0] or text in skip:", "if text in SILENT:",
       check="pytest:tests/test_readable.py::test_one_comment_per_block",
       why="a readability defect: comments do not change what the code computes"),
    _g("nesting-right-operand", "both printers", "right operands of - and / printed without parentheses",
       PRINTING, "        right = self.wrap(b, p, strict=True)\n", "        right = self.wrap(b, p)\n"),
    _g("nesting-multi-use", "both printers", "a temporary used twice printed nested", PRINTING,
       "            if not st.named and counts[st.target] == 1 and sizes[st.target] <= NEST_MAX:\n",
       "            if not st.named and sizes[st.target] <= NEST_MAX:\n",
       check="pytest:tests/test_lowering.py::test_expand_call_replaces_a_call_by_operations",
       why="every unnamed temporary of an unexpanded step is used once; the expanded calls of "
           "test_lowering.py use one twice"),
    # --- the final lowering
    _g("ops-subtraction-lost", "lowering (ops)", "negative terms added instead of subtracted", OPS,
       'acc = self.emit("sub" if n else "add",', 'acc = self.emit("add" if n else "add",'),
    _g("ops-positive-term-not-first", "lowering (ops)", "a sum's leading negative term kept first (-xd + y)", OPS,
       "first = next((i for i, n in enumerate(neg) if not n), 0)", "first = 0",
       check="pytest:tests/test_readable.py::test_natural_term_order",
       why="a readability defect: C and Python print the same op list, so only the term-order test sees it"),
    _g("ops-power-one-factor-short", "lowering (ops)", "an integer power with one factor too few", OPS,
       'prod = self._fold("mul", [b] * abs(int(ex)), ctype)', 'prod = self._fold("mul", [b] * max(abs(int(ex)) - 1, 1), ctype)'),
    _g("ops-denominator-multiplied", "lowering (ops)", "a denominator multiplied instead of divided", OPS,
       'top = self.emit("div", (top, self._fold("mul"', 'top = self.emit("mul", (top, self._fold("mul"'),
    _g("ops-piecewise-order", "lowering (ops)", "a Piecewise's conditions tested last first", OPS,
       "for c, v in reversed(vals):", "for c, v in vals:",
       designs=(("spteso_ptnsmc", "sim-a", "double"),)),
    _g("ops-literal-not-float32", "lowering (ops)", "float32 literals held unrounded", "pt_codegen/lowering/nodes.py",
       "                v = to_float32(v)\n", "                pass\n"),
    # --- the whole-step lowering
    _g("step-xh3-next-unchecked", "lowering (step)", "xh3_next dropped from the result check", STEP,
       'if k != "u_prev" and k not in prog.cache_fields]', 'if k not in ("u_prev", "xh3") and k not in prog.cache_fields]',
       why=XH3_IN_U),
    _g("step-no-input-bounds", "lowering (step)", "input bounds not checked (finiteness only)", STEP,
       "        if f.name in prog.input_limits:\n", "        if False:\n"),
    _g("step-safe-command-zero", "lowering (step)", "safe output u = 0 instead of the held command", STEP,
       '(Set(U_HELD, _sym("u_prev")),)', "(Set(U_HELD, sp.Integer(0)),)"),
    _g("step-no-state-check", "lowering (step)", "the state's values not checked (a state init never wrote passes)",
       STEP, 'return [_sym(f.name) for f in prog.state if f.ctype == "double" and f.name not in cache]', "return []"),
    _g("step-held-command-not-checked", "lowering (step)", "the held command used even when it is not finite", STEP,
       'Declare(U_HELD, "real", sp.Integer(0))', 'Declare(U_HELD, "real", _sym("u_prev"))'),
    _g("step-no-prediction", "lowering (step)", "no model-only prediction on a rejected sample", STEP,
       "    if prog.predict_state:\n", "    if False:\n"),
    _g("step-tick-by-two", "lowering (step)", "the counter advanced by 2", STEP,
       'tick + 1, "uint32_t"', 'tick + 2, "uint32_t"'),
    _g("step-bad-result-as-bad-input", "lowering (step)", "a non-finite result reported as bad input", STEP,
       '(Set("status", Status("BAD_RESULT")),)', '(Set("status", Status("BAD_INPUT")),)'),
    _g("step-xh2-not-written", "lowering (step)", "the next xh2 not written back", STEP,
       'commit += [Store("st", k, v, kinds[k]) for k, v in prog.next_state.items()]',
       'commit += [Store("st", k, v, kinds[k]) for k, v in prog.next_state.items() if k != "xh2"]'),
    _g("time-next-computed-twice", "lowering (scheme)", "t_k+1 recomputed in the phase test and the branch",
       "pt_codegen/model/schemes/sampled_law.py", "    if not at.is_Symbol:\n        at = lb.let", "    if False:\n        at = lb.let",
       check="pytest:tests/test_readable.py::test_time_computed_once",
       why="a readability defect: the same expression computed twice gives the same value"),
    # --- optimisation passes
    _g("lazy-arms-swapped", "pass (lazy arms)", "a select turned into a branch with its arms swapped",
       "pt_codegen/lowering/sink.py", "LIf(sel.args[0], arms[0], arms[1])", "LIf(sel.args[0], arms[1], arms[0])"),
    _g("lazy-arm-takes-shared-op", "pass (lazy arms)", "an operation a later statement reads moved into an arm",
       "pt_codegen/lowering/sink.py", "not users.get(body[k].target, set()) <= chosen:",
       "not users.get(body[k].target, set()) <= chosen | set(range(i + 1, len(body))):"),
    _g("cse-negation-lost", "pass (CSE)", "a negated temporary inlined without its sign", IR,
       "            trivial[tmp] = texpr\n", "            trivial[tmp] = -texpr if texpr.is_Mul else texpr\n"),
    _g("cse-temporary-renumbered", "pass (CSE)", "two temporaries given one name", IR,
       'renames[a.target] = sp.Symbol(f"{prefix}{len(renames)}", real=True)',
       'renames[a.target] = sp.Symbol(f"{prefix}{len(renames) // 2}", real=True)'),
    _g("fold-reciprocal-power", "pass (folding)", "1/c**k folded as inv_c**(k-1)", IR,
       "mapping[c.symbol ** -k] = inv ** k", "mapping[c.symbol ** -k] = inv ** max(k - 1, 1)", designs=(),
       check="pytest:tests/test_ir.py::test_fold_reciprocals_multiplies_by_a_constant_folded_once",
       why="verify cannot see it: no design divides by a power of a folded constant (the folded "
           "divisors are b0, Ts and the Ackermann and Gam constants, each to the power -1); the folding "
           "pass's unit test divides by c**2"),
    _g("fold-reciprocal-value", "pass (folding)", "1/c folded 2^-30 off", IR,
       "Constant(inv, 1.0 / c.value,", "Constant(inv, 1.0 / c.value * (1 + 2.0**-30),", designs=EXPLICIT),
    _g("fold-reciprocal-value-tiny", "pass (folding)", "1/c folded 2^-40 (9e-13) off", IR,
       "Constant(inv, 1.0 / c.value,", "Constant(inv, 1.0 / c.value * (1 + 2.0**-40),", designs=EXPLICIT),
    _g("step-rules-drop-read", "lowering (parameter check)", "the step leaves out the rule of a parameter it reads",
       "pt_codegen/lowering/paramcheck.py", "return tuple(r for r in rules_ if not", "return tuple(r for r in rules_[1:] if not"),
    _g("bounded-input-isfinite-only", "lowering (input checks)", "a bounded input checked for finiteness only",
       "pt_codegen/lowering/step.py", "        if f.name in prog.input_limits:\n            terms.append(",
       "        if False:\n            terms.append("),
    _g("elementary-abs-as-neg", "lowering (elementary)", "|x| in a generated function computed as -x",
       "pt_codegen/lowering/elementary/expand.py", 'out.append(Op(op.target, types[op.target], "call", args, "fabs"))',
       'out.append(Op(op.target, types[op.target], "neg", args))'),
    _g("min-max-ignores-nan", "lowering (min/max)", "min/max ignore a NaN operand (C's fmax rule)",
       "pt_codegen/lowering/ops.py", 'b_nan = self.emit("ne", (b, b), "bool")', 'b_nan = self.emit("ne", (a, a), "bool")',
       why="equivalent for these designs: their one max is the Newton start's, max(|r|/(1 + h K), "
           "(|r| - h bound)/(1 + h k_sat)); both operands divide |r| by finite checked terms, so they "
           "are NaN together or not at all (the command limits are a clamp by comparisons, not min/max)"),
    _g("dead-code-drops-branch-target", "pass (dead code)", "a needed branch target pruned", IR,
       "targets = tuple(t for t in st.targets if t in needed)",
       "targets = tuple(t for t in st.targets if t in needed)[:1]"),
    _g("check-cache-key-one-member", "lowering (parameter check cache)",
       "the cache's key compares the first member only (a retune of another is not seen)",
       "pt_codegen/lowering/step.py", "same = All(tuple(SameBits(_sym(k), _sym(v)) for k, v in prog.seen_fields.items()))",
       "same = All(tuple(SameBits(_sym(k), _sym(v)) for k, v in list(prog.seen_fields.items())[:1]))"),
    # --- templates
    _g("c-template-same-bits-always", "C template", "same_bits() says every pair is the same (C only)", C_TPL,
       "    return ia == ib;", "    return ia == ib || ia != ib;"),
    _g("c-template-no-finite-math-guard", "C template", "the #error under __FINITE_MATH_ONLY__ removed", C_TPL,
       "#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__", "#if 0", check="fast-math"),
    _g("h-template-status-code", "C header template", "BAD_INPUT defined as 2", H_TPL,
       "#define {{ upper }}_BAD_INPUT 1", "#define {{ upper }}_BAD_INPUT 2"),
    _g("c-template-defaults-doubled", "C template", "every default parameter doubled in C", C_TPL,
       "    .{{ d.name }} = {{ d.c }},", "    .{{ d.name }} = 2 * {{ d.c }},"),
    _g("c-template-no-init", "C template", "init's body left out", C_TPL,
       "{% for line in init_lines %}\n{{ line }}\n{% endfor %}", "{% for line in init_lines %}\n{% endfor %}"),
    _g("py-template-div-by-zero", "Python template", "x/0 gives 0 instead of +-inf", PY_TPL,
       "        return math.copysign(math.inf, a) * math.copysign(1.0, b)", "        return 0.0", designs=(),
       check=f"pytest:{HELPERS}::test_division_is_c_division", why=DIV_WHY),
    _g("py-template-cos-inf", "Python template", "cos(inf) gives 0 instead of NaN", PY_TPL,
       "return math.nan if math.isinf(x) else math.cos(x)", "return 0.0 if math.isinf(x) else math.cos(x)",
       designs=(), check=f"pytest:{HELPERS}::test_elementary_helpers_are_c[cos]",
       why="verify cannot see it: unreachable since the elementary functions are generated (pt_codegen/lowering/elementary): a design "
           "generated with the default expand_call calls no cos, so the reference's _cos helper is dead"),
    _g("py-template-no-libm-float", "Python template", "float32 reference never binds the C library's functions", PY_TPL,
       "LIBM_FLOAT = len(found) == len(_DOUBLE_OF)", "LIBM_FLOAT = False", designs=(BOTH[1],)),
    # --- emitted files
    _e("emitted-bad-input-reported-ok", "a bad input reported as OK (C and Python)",
       [(f"{SIM_A}/{SIM_A}.c", "status = PTESO_PTSMC_SIM_A_BAD_INPUT;", "status = PTESO_PTSMC_SIM_A_OK;"),
        (f"{SIM_A}/{SIM_A}_ref.py", "status = BAD_INPUT", "status = OK")]),
    _e("emitted-u-unchecked", "u_raw dropped from the result check (C and Python)", why=
       "equivalent: u enters the next estimate (Bd_1*u, Bd_1 != 0), so a non-finite u makes xh1_next "
       "non-finite and the sample is rejected anyway; the check of u is redundant for these observers",
       edits=
       [(f"{SIM_A}/{SIM_A}.c", "if (isfinite(u_raw) && isfinite(xh1_next)", "if (isfinite(xh1_next)"),
        (f"{SIM_A}/{SIM_A}_ref.py", "if (math.isfinite(u_raw)\n                        and math.isfinite(xh1_next)",
         "if (math.isfinite(xh1_next)")]),
    _e("emitted-xh3-next-unchecked", "xh3_next dropped from the result check (C and Python)", why=XH3_IN_U, edits=
       [(f"{SIM_A}/{SIM_A}.c", " && isfinite(xh3_next)", ""),
        (f"{SIM_A}/{SIM_A}_ref.py", "\n                        and math.isfinite(xh3_next)", "")]),
    _e("emitted-safe-output-changed", "safe output u = 0 instead of the held command (C and Python)",
       [(f"{SIM_A}/{SIM_A}.c", "out->u = u_held;", "out->u = 0.0;"),
        (f"{SIM_A}/{SIM_A}_ref.py", "out.u = u_held", "out.u = 0.0")]),
    _e("emitted-default-gain-changed", "default k1 changed in C and Python, manifest keeps 20",
       [(f"{SIM_A}/{SIM_A}.c", ".k1 = 20.0,", ".k1 = 21.0,"),
        (f"{SIM_A}/{SIM_A}_ref.py", "k1: float = 20.0", "k1: float = 21.0")]),
    _e("emitted-constant-changed", "Bd_2 changed by 1e-9 in C and Python",
       [(f"{SIM_A}/{SIM_A}.c", "Bd[3] = {0.24251237243484935, 4653.307213912498, 0.0};",
         "Bd[3] = {0.24251237243484935, 4653.307218912498, 0.0};"),
        (f"{SIM_A}/{SIM_A}_ref.py", "Bd = (0.24251237243484935, 4653.307213912498, 0.0)",
         "Bd = (0.24251237243484935, 4653.307218912498, 0.0)")]),
    _e("emitted-sign-flip-c", "e1 = y + xd in the C only",
       [(f"{SIM_A}/{SIM_A}.c", "const double e1 = y - xd;", "const double e1 = y + xd;")]),
    _e("emitted-prediction-dropped", "the predicted xh1 not written back (C and Python)",
       [(f"{SIM_A}/{SIM_A}.c", "st->xh1 = xh1_pred;", "st->xh1 = xh1;"),
        (f"{SIM_A}/{SIM_A}_ref.py", "st.xh1 = xh1_pred", "st.xh1 = xh1")]),
    _e("emitted-tick-by-two", "the counter advanced by 2 (C and Python)",
       [(f"{SIM_A}/{SIM_A}.c", "st->tick = tick + 1u;", "st->tick = tick + 2u;"),
        (f"{SIM_A}/{SIM_A}_ref.py", "st.tick = ((tick + 1) & 0xFFFFFFFF)\n", "st.tick = ((tick + 2) & 0xFFFFFFFF)\n")]),
    _e("emitted-bound-doubled", "|y| bound doubled (C and Python)",
       [(f"{SIM_A}/{SIM_A}.c", "(fabs(y) <= p->y_abs_max", "(fabs(y) <= 2.0 * p->y_abs_max"),
        (f"{SIM_A}/{SIM_A}_ref.py", "(math.fabs(y) <= p.y_abs_max", "(math.fabs(y) <= 2.0 * p.y_abs_max")]),
    _e("emitted-manifest-ts", "the manifest's Ts changed (files untouched)",
       [(f"{SIM_A}/manifest.json", '  "Ts": 0.0001,\n  "precision"', '  "Ts": 0.0002,\n  "precision"')]),
    _e("emitted-f32-bad-input-reported-ok", "float32 design: a bad input reported as OK (C and Python)",
       [(f"{SIM_A_F32}/{SIM_A_F32}.c", "status = PTESO_PTSMC_SIM_A_F32_BAD_INPUT;", "status = PTESO_PTSMC_SIM_A_F32_OK;"),
        (f"{SIM_A_F32}/{SIM_A_F32}_ref.py", "status = BAD_INPUT", "status = OK")], designs=(SIM_A_F32,)),
    _e("emitted-f32-safe-output-changed", "float32 design: safe output u = 0 (C and Python)",
       [(f"{SIM_A_F32}/{SIM_A_F32}.c", "out->u = u_held;", "out->u = 0.0f;"),
        (f"{SIM_A_F32}/{SIM_A_F32}_ref.py", "out.u = u_held", "out.u = 0.0")], designs=(SIM_A_F32,)),
]
