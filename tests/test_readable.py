"""The generated C and Python read like hand-written code (issue 10 item 8), on the committed
designs and on variants generated here with the current code (so a generator defect shows even
before ``make generated``):

* one comment per block: no comment text on two lines of a file;
* natural term order: ``y - xd``, not ``-xd + y``; ``x - 0.5``, not ``x + -0.5``;
* the time of every sample on the grid computed once per step (t_k, t_k+1...);
* matrices as whole arrays read by index (``Phi[0][1]``), no ``Phi_12`` scalar in the code.
"""
from __future__ import annotations

import collections
import re
from pathlib import Path

import pytest
import sympy as sp

from conftest import COMMITTED
from printing_helpers import check_literals_round_trip, print_both
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.backends.python.printer import PyPrinter
from pt_codegen.lowering.nodes import Lit, Op, Var

#: Variants beyond the committed designs: RK4 stage gains, the explicit law, the nonlinear
#: ZOH phase, float32 (scheme, preset, design values).
VARIANTS = [
    ("pteso_ptsmc", "sim-a", {"design__discretization": "rk4", "design__controller": "explicit"}),
    ("pteso_ptsmc", "sim-a", {"design__precision": "single"}),
    ("spteso_ptnsmc", "exp", {"design__discretization": "rk4"}),
    ("fteso_csmc", "exp", {"design__discretization": "euler", "design__controller": "explicit"}),
]


def _render(scheme: str, preset: str, values: dict) -> dict[str, str]:
    from pt_codegen.design.design import load_design
    from pt_codegen.lowering.discretize import build_step
    from pt_codegen.codegen.emit import render

    d = load_design(scheme, preset).with_values(**values)
    return render(build_step(d), d)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> list[Path]:
    """The variants, generated with the current code into a temporary folder each."""
    dirs = []
    for k, (scheme, preset, values) in enumerate(VARIANTS):
        files = _render(scheme, preset, values)
        d = tmp_path_factory.mktemp(f"variant{k}")
        for name, text in files.items():
            (d / name).write_text(text)
        dirs.append(d)
    return dirs


@pytest.fixture(scope="module")
def sources(fresh) -> dict[str, str]:
    """File label -> text of every C source and Python reference: committed and fresh."""
    out = {}
    for gen_dir in [*COMMITTED, *fresh]:
        for p in sorted(gen_dir.iterdir()):
            if p.suffix in (".c", ".py"):
                out[f"{gen_dir}/{p.name}"] = p.read_text()
    return out


def comments(label: str, text: str) -> list[str]:
    """The comment texts of a C source (``/* ... */``) or a Python file (``# ...``)."""
    if label.endswith(".c"):
        return re.findall(r"/\*\s*(.*?)\s*\*/", text, re.S)
    return re.findall(r"#\s(.*)$", text, re.M)


def step_body(label: str, text: str) -> str:
    """The step function's text (C ``*_step(...) {...}`` or Python ``def step``)."""
    key = "_step(" if label.endswith(".c") else "\ndef step("
    return text[text.index(key):]


def test_one_comment_per_block(sources):
    """No comment text appears on two lines of one file: a run of statements that share a
    comment shows it once, an array shows it once, the else arm does not repeat the then arm's."""
    for label, text in sources.items():
        repeated = {c: n for c, n in collections.Counter(comments(label, text)).items() if n > 1}
        assert not repeated, (label, repeated)


_NEG_FIRST = re.compile(r"(?:= |\(|return )-[A-Za-z_][\w\[\]]*(?:->\w+)? [+] ")
_ADD_NEG_LITERAL = re.compile(r" [+-] -\d")


def test_natural_term_order(sources):
    """A sum starts with a positive term where it has one, and a negative literal is subtracted,
    not added: in the printers (one expression each) and in every generated file."""
    y, xd, a, b, c = sp.symbols("y xd a b c", real=True)
    assert print_both(y - xd, ["y", "xd"]) == ("y - xd", "y - xd")
    assert print_both(c - a - b, ["a", "b", "c"])[0] == "c - a - b"
    assert print_both(-a - b, ["a", "b"])[0] == "-a - b"
    x = Var("x", "double")
    op = Op("r", "double", "add", (x, Lit.of(-0.5, "double")), named=True)
    assert CPrinter(False, "X").lines([op], 0) == ["const double r = x - 0.5;"]
    assert PyPrinter(False).lines([op], 0) == ["r = x - 0.5"]
    for label, text in sources.items():
        body = step_body(label, text)
        assert not _NEG_FIRST.search(body), (label, _NEG_FIRST.search(body).group(0))
        assert not _ADD_NEG_LITERAL.search(body), (label, _ADD_NEG_LITERAL.search(body).group(0))


#: t_k and t_k+n as the C prints them: k*Ts (double) or k/rate (float32).
#: t_k and t_k+j as the step prints them: Ts*((real)tick), Ts*(((real)tick) + 1.0) (the sum in the
#: real type, issue 19: no wrap), and the float32 forms over ``rate``.
_TIME_C = re.compile(r"Ts \* \(\((?:double|float)\)tick\)|Ts \* \(\(\((?:double|float)\)tick\) \+ \d+\.0f?\)"
                     r"|\(\((?:double|float)\)tick\) / rate|\(\(\((?:double|float)\)tick\) \+ \d+\.0f?\) / rate")


def test_time_computed_once(sources):
    """Each sample time (t_k, t_k+1, ...) is computed on one line of the C step: the phase tests
    and the branches read the named time."""
    for label, text in sources.items():
        if not label.endswith(".c"):
            continue
        body = step_body(label, text)
        seen = collections.Counter(m.group(0) for m in _TIME_C.finditer(body))
        assert seen or "tick" not in body, label  # the pattern finds t_k where there is a counter
        assert all(n == 1 for n in seen.values()), (label, seen)


def test_matrices_are_arrays(sources):
    """Phi (and Bd, Ack, Gam where a design has them) is one array, read by index in the step;
    no entry is printed as a scalar constant of its own."""
    for label, text in sources.items():
        if not label.endswith(".c") or "Phi" not in text:
            continue
        assert re.search(r"^static const (double|float) Phi\[3\]\[3\] = \{$", text, re.M), label
        assert re.search(r"\bPhi\[\d\]\[\d\]", step_body(label, text)), label
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # the manifest's names only in comments
        assert not re.search(r"\b(Phi|Bd|Gam|Ack\d)_\d+\b", code), label


def test_fresh_arrays_round_trip(fresh):
    """The variants' constants and arrays parse back to the generator's numbers in the C and the
    Python (the committed designs: tests/test_codegen.py::test_literals_round_trip)."""
    for d in fresh:
        check_literals_round_trip(d)


#: Words that describe a refused or rejected sample: never the comment of an arm that runs when
#: its condition holds, unless the condition itself is negated (``!(...)``, ``!=``).
_REFUSAL = re.compile(r"out of range|rejected|reject |not finite|non-finite", re.I)
_IF = re.compile(r"^\s*if \((?P<cond>.*?)\) \{(?: /\* (?P<tail>.*?) \*/)?$", re.S)


def wrong_arm_comments(c_text: str) -> list[str]:
    """The ``if`` statements of ``c_text`` whose comment (trailing, or the comment line right
    above) speaks of a refusal while the condition is the accepting one."""
    lines = c_text.splitlines()
    out = []
    i = 0
    while i < len(lines):
        if not lines[i].lstrip().startswith("if ("):
            i += 1
            continue
        j = i
        while not lines[j].rstrip().endswith(("{", "*/")) and j + 1 < len(lines):
            j += 1
        m = _IF.match("\n".join(lines[i:j + 1]))
        above = lines[i - 1].strip() if i else ""
        comment = (m["tail"] or "") if m else ""
        if above.startswith("/*") and above.endswith("*/"):
            comment += " " + above
        cond = m["cond"] if m else ""
        if _REFUSAL.search(comment) and not (cond.startswith("!") or "!=" in cond):
            out.append(f"line {i + 1}: if ({cond[:60]}) /* {comment.strip()} */")
        i = j + 1
    return out


def test_comments_on_their_own_arm_and_lines_within_100_columns(sources):
    """No refusal comment on an accepting arm (issue 19: `if (params_ok) { /* parameters out of
    range ... */`), and no line of the generated C over 100 characters (clang-format's
    ColumnLimit); the planted old comment is caught."""
    for label, text in sources.items():
        if not label.endswith(".c"):
            continue
        assert wrong_arm_comments(text) == [], label
        long = [n + 1 for n, line in enumerate(text.splitlines()) if len(line) > 100]
        assert long == [], (label, long[:5])
    for header in (h for d in COMMITTED for h in d.glob("*.h")):
        assert max(len(line) for line in header.read_text().splitlines()) <= 100, header
    planted = "    if (params_ok) { /* parameters out of range: nothing is computed from them */\n        x = 1;\n    }\n"
    assert wrong_arm_comments(planted) != []
    assert wrong_arm_comments(planted.replace("if (params_ok)", "if (!(params_ok))")) == []


#: A range rule of a parameter as printed: ``p->k0 >= 1e-30`` (C), ``p.k0 >= 1e-30`` (Python),
#: ``_f(p.k0) >= 1.0000000031710769e-30`` (the float32 reference), and the relations between
#: parameters (``p->T1 < p->T2``).
_MEMBER = r"(?:_f\()?\bp(?:->|\.)\w+\)?"
_RULE = re.compile(rf"{_MEMBER} (?:>=|<=|<|>) (?:{_MEMBER}|[-+]?[0-9][0-9.e+-]*)(?=\)|;|:| &&| \|\|| and | or |\s*$| #)", re.M)


def printed_rules(text: str) -> collections.Counter:
    """How often each parameter rule is printed in ``text``."""
    return collections.Counter(m.group(0).replace("->", ".") for m in _RULE.finditer(text))


def test_parameter_rules_printed_once(sources):
    """Each parameter rule is printed once per file (issue 19: check_params, init and the step's
    recheck printed the range check two or three times): check_params adds the init-only rules
    to step_params_ok, which the step's check calls.  A planted second copy is caught."""
    for label, text in sources.items():
        counts = printed_rules(text)
        assert counts, label  # the rules are there, and the pattern sees them
        assert [r for r, n in counts.items() if n > 1] == [], label
    some = next(t for lab, t in sources.items() if lab.endswith(".c"))
    rule = next(iter(printed_rules(some)))
    assert max(printed_rules(some + "\n" + rule.replace(".", "->", 1) + ";\n").values()) == 2
