"""Safe generation: no design file can inject code, and a failed generation changes nothing.

Design files are untrusted text.  Names reach the C only as validated C identifiers, numbers
only as literals printed from parsed floats, and the one free-text key (design.description)
only as a checked single line inside a C comment.  The emitter checks again, so a Design built
by hand cannot inject either.  Output is written atomically.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import jinja2
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from conftest import require_compiler
from pt_codegen.backends import c as c_backend
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.codegen.emit import render
from pt_codegen.codegen.outdir import OutputError, write_generated
from pt_codegen.codegen.emit import generate
from pt_codegen.core.spec import DesignError


def design_file(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "evil.toml"
    f.write_text(text, encoding="utf-8")
    return f


def toml_string(value: str) -> str:
    """``value`` as a TOML basic string (escapes for quote, backslash and control characters)."""
    out = []
    for c in value:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


NASTY_NAMES = [
    "x; int evil(void) { return 0; } int y",
    "ctrl */ int evil; /*",
    "ctrl\n#include <stdlib.h>",
    'ctrl"',
    "ctrl'",
    "ctrl name",
    "ctrl-name",
    "_ctrl",
    "__attribute__",
    "ctrl\\",
    "ctrl\u00e9",
    "9ctrl",
    "while",
    "a" * 49,
    "",
]


@pytest.mark.parametrize("name", NASTY_NAMES, ids=range(len(NASTY_NAMES)))
def test_design_name_must_be_a_safe_c_identifier(tmp_path, name):
    """design.name prefixes every generated symbol: anything but a plain C identifier (letters,
    digits, '_', not leading '_' or a digit, no keyword, at most 48 characters) is refused with
    the file and key named."""
    f = design_file(tmp_path, f"[design]\nname = {toml_string(name)}\n")
    with pytest.raises(DesignError) as info:
        load_design("pteso_ptsmc", "sim-a", f)
    assert str(f) in str(info.value) and "design.name" in str(info.value)


NASTY_DESCRIPTIONS = [
    "ok */ int evil = 1; /*",
    "nested /* comment",
    "two\nlines",
    "carriage\rreturn",
    "tab\tseparated",
    "line splice \\",
    "trigraph ??/ splice \\",
    "non-ASCII \u00b5m",
    "NUL \x00 byte",
    "x" * 201,
]


@pytest.mark.parametrize("text", NASTY_DESCRIPTIONS, ids=range(len(NASTY_DESCRIPTIONS)))
def test_description_cannot_leave_its_comment(tmp_path, text):
    """design.description is printed into the header's comment: comment delimiters, newlines
    and other control characters, backslashes (line splices), non-ASCII and over-long text are
    refused at load time, naming the file and key."""
    f = design_file(tmp_path, f"[design]\ndescription = {toml_string(text)}\n")
    with pytest.raises(DesignError) as info:
        load_design("pteso_ptsmc", "sim-a", f)
    assert str(f) in str(info.value) and "design.description" in str(info.value)


@pytest.mark.parametrize("text", [
    '[controller]\n"k1; system(\\"x\\")" = 1.0\n',
    "[controller]\nk1 = \"1.0); evil(\"\n",
    "[controller]\nk1 = [1.0]\n",
    "[design]\nTs = \"1e-4\"\n",
    "[\"design */ evil\"]\nTs = 1e-4\n",
])
def test_keys_and_numbers_cannot_carry_code(tmp_path, text):
    """Unknown keys (whatever their spelling) and non-numbers in numeric keys are refused:
    only parsed floats reach the printers."""
    with pytest.raises(DesignError):
        load_design("pteso_ptsmc", "sim-a", design_file(tmp_path, text))


@pytest.fixture(scope="module")
def sim_a():
    d = load_design("pteso_ptsmc", "sim-a")
    return d, build_step(d)


def test_emitter_refuses_a_hand_built_design(sim_a):
    """A Design constructed directly (skipping the loader's validation) with a malicious
    description, name, preset or a string where a number belongs is refused by the emitter
    itself before anything is printed."""
    d, prog = sim_a
    bad = [
        replace(d, values={**d.values, "design.description": "x */ int evil; /*"}),
        replace(d, values={**d.values, "design.name": "x;y"}),
        replace(d, preset="sim-a */ int evil; /*"),
        replace(d, values={**d.values, "design.Ts": "1e-4; int evil"}),
    ]
    for design in bad:
        with pytest.raises((ValueError, TypeError)):
            render(prog, design)
    progs = [replace(prog, param_defaults={**prog.param_defaults, "k1": "20.0; evil()"}),
             replace(prog, name="evil */")]
    for p in progs:
        with pytest.raises((ValueError, TypeError)):
            render(p, d)


def _code_without_comments(text: str, tmp_path: Path) -> str:
    """The C text with comments removed by the compiler's own preprocessor (no macro expansion)."""
    f = tmp_path / "x.c"
    f.write_text(text, encoding="utf-8")
    res = subprocess.run(["gcc", "-fpreprocessed", "-dD", "-E", "-P", str(f)], capture_output=True, text=True, check=True)
    return res.stdout


@pytest.mark.long
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.one_of(st.text(alphabet=st.characters(min_codepoint=0, max_codepoint=0x24F), max_size=60),
                      st.text(alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=60)))
@example(text="a * / b 'q' \"qq\" ??= #define X 1 // not a comment end")
def test_any_accepted_description_changes_only_the_comment(tmp_path_factory, sim_a, text):
    """For arbitrary text (hypothesis, control characters, '*', '/', quotes, backslash,
    non-ASCII included): either the loader refuses it, or the generated header and source,
    with comments stripped by gcc's preprocessor, are token-for-token those of the preset's own
    description: the text cannot reach the code."""
    require_compiler("gcc")
    d, prog = sim_a
    tmp = tmp_path_factory.mktemp("desc")
    try:
        d2 = d.with_values(design__description=text)
    except DesignError:
        return
    base, new = render(prog, d), render(prog, d2)
    for name in (f"{prog.name}.h", f"{prog.name}.c"):
        assert _code_without_comments(new[name], tmp) == _code_without_comments(base[name], tmp)
    assert text in new[f"{prog.name}.h"]


@pytest.mark.parametrize("name", ["u", "t", "phi", "bd", "xh1", "tmp0", "f", "main", "rate", "t1",
                                  "p", "st", "in", "out", "sin", "tanh", "isfinite"])
def test_unusual_but_valid_names_compile(tmp_path, name):
    """Valid prefixes that equal locals, constants, parameters, the step's own arguments or
    <math.h> functions (u, t, xh1, tmp0, rate, p, st, in, out, sin...) generate code that
    compiles under the strict flags: generated globals are <name>_init/_step/_state/..., and
    the prefix never stands alone, so no local or libm name is shadowed."""
    cc = require_compiler("gcc")
    from pt_codegen.toolchain.build import load_manifest, strict_flags

    d = load_design("pteso_ptsmc", "exp").with_values(design__name=name, design__precision="single")
    out = generate(d, tmp_path)
    m = load_manifest(out)
    res = subprocess.run([cc, *strict_flags(m), "-O2", "-c", str(out / m["files"]["source"]), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr


# --- atomic output ----------------------------------------------------------------------------

def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture
def existing(tmp_path):
    """A generated sim-a folder in tmp_path/out, and its bytes."""
    out = tmp_path / "out"
    d = load_design("pteso_ptsmc", "sim-a")
    target = generate(d, out)
    return d, out, target, snapshot(target)


def assert_untouched(out: Path, target: Path, before: dict[str, bytes]) -> None:
    assert snapshot(target) == before
    assert sorted(p.name for p in out.iterdir()) == [target.name]  # no temporary or .old left


def test_template_error_leaves_existing_output(existing, tmp_path, monkeypatch):
    """A template that fails while rendering (an undefined variable, StrictUndefined) makes
    generate raise and leaves the previous output byte for byte, with no temporary folder."""
    d, out, target, before = existing
    broken = tmp_path / "templates"
    shutil.copytree(c_backend.templates_dir(), broken)
    src = broken / "step.c.j2"
    src.write_text(src.read_text() + "{{ no_such_variable }}\n")
    monkeypatch.setattr(c_backend, "templates_dir", lambda: broken)
    with pytest.raises(jinja2.UndefinedError):
        generate(d.with_values(controller__k1=40.0), out)
    assert_untouched(out, target, before)


def test_failure_while_writing_leaves_existing_output(existing, monkeypatch):
    """An exception after two of the four files are written (a full disk, say) leaves the
    previous output intact and removes the partial temporary folder."""
    d, out, target, before = existing
    real = Path.write_text
    calls = []

    def flaky(self, *a, **k):
        calls.append(self)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", flaky)
    with pytest.raises(OutputError, match="No space left on device"):
        generate(d.with_values(controller__k1=40.0), out)
    assert len(calls) == 3
    assert_untouched(out, target, before)


def test_failure_during_the_swap_restores_the_old_folder(existing, monkeypatch):
    """If moving the new folder in fails after the old one was moved aside, the old one is
    moved back: the target is never left missing."""
    d, out, target, before = existing
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:
            raise OSError(5, "I/O error")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OutputError):
        generate(d.with_values(controller__k1=40.0), out)
    assert len(calls) == 3  # aside, (failed) in, back
    assert_untouched(out, target, before)


def test_interrupted_swap_is_recovered(existing):
    """A process killed between the two moves leaves only .<name>.old; the next write puts it
    back before anything else, so even a failing next write leaves the old output in place."""
    d, out, target, before = existing
    os.replace(target, out / f".{target.name}.old")
    with pytest.raises(ValueError):
        write_generated({"../escape.c": "x"}, target)  # refused: not a plain file name
    assert_untouched(out, target, before)


def test_successful_regeneration_replaces_the_folder(existing):
    """The positive case: a new design replaces the folder's files (k1 changed in the C)."""
    d, out, target, before = existing
    generate(d.with_values(controller__k1=40.0), out)
    after = snapshot(target)
    assert after.keys() == before.keys() and after != before
    assert b".k1 = 40.0," in after[f"{target.name}.c"]
    assert sorted(p.name for p in out.iterdir()) == [target.name]
