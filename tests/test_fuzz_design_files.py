"""Hypothesis over whole design files (issue 12): any TOML document -- known and unknown keys,
values of every TOML type and magnitude, NaN and inf, strings where numbers belong, non-UTF-8
encodings -- makes ``pt-codegen generate`` exit 0, 1 or 2 with no traceback (an internal error
is exit 3), exit 2 with exactly one error line, and leaves everything outside ``--out`` as it
was."""
from __future__ import annotations

import datetime
import math
from decimal import Decimal
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from pt_codegen.cli import main
from pt_codegen.design.design import load_design, specs_for

PRESET = load_design("pteso_ptsmc", "sim-a").values
SPECS = specs_for("pteso_ptsmc")
SECTIONS = sorted({p.split(".")[0] for p in SPECS})


def toml_key(k: str) -> str:
    return toml_value(k)


def toml_value(v) -> str:
    """``v`` as TOML text (floats with nan/inf, strings escaped, lists, dates)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        out = []
        for c in v:
            if c in '"\\':
                out.append("\\" + c)
            elif ord(c) < 0x20 or ord(c) == 0x7F or 0xD800 <= ord(c) <= 0xDFFF:
                out.append(f"\\u{ord(c) if ord(c) < 0xD800 else 0xFFFD:04x}")
            else:
                out.append(c)
        return '"' + "".join(out) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    raise TypeError(v)


def to_toml(doc: dict[str, dict[str, object]]) -> str:
    return "".join(f"[{toml_key(sec)}]\n" + "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in table.items())
                   for sec, table in doc.items())


def scaled(path: str, decades: int) -> st.SearchStrategy:
    """The preset's value of ``path`` times a power of ten within ``decades`` (plausible to
    absurd), or negated."""
    base = PRESET.get(path)
    if not isinstance(base, float) or base == 0.0:
        return st.floats(allow_nan=True, allow_infinity=True)
    return st.builds(lambda e, f, sgn: sgn * float(Decimal(base) * Decimal(f) * Decimal(10) ** e),
                     st.integers(-decades, decades), st.sampled_from([1, 2, 5]), st.sampled_from([1, 1, 1, -1]))


ANY_VALUE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-2**63, max_value=2**63 - 1),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["zoh", "rk4", "euler", "single", "double", "measured", "estimated", "1", "ctrl"]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=3),
    st.dates(),
)


@st.composite
def design_docs(draw) -> dict[str, dict[str, object]]:
    doc: dict[str, dict[str, object]] = {}
    for _ in range(draw(st.sampled_from([1, 1, 2, 3]))):
        if draw(st.integers(0, 9)) == 0:  # an unknown section or key
            sec = draw(st.one_of(st.sampled_from(SECTIONS), st.text(min_size=1, max_size=8)))
            key = draw(st.text(min_size=1, max_size=8))
            doc.setdefault(sec, {})[key] = draw(ANY_VALUE)
            continue
        path = draw(st.sampled_from(sorted(SPECS)))
        sec, key = path.split(".", 1)
        value = draw(st.one_of(scaled(path, 1), scaled(path, 2), scaled(path, 330), ANY_VALUE))
        doc.setdefault(sec, {})[key] = value
    return doc


ENCODINGS = ["utf-8", "utf-8", "utf-8", "utf-8-sig", "utf-16", "latin-1", "cp1252"]


def snapshot(root: Path, skip: Path) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")):
        if p == skip or skip in p.parents:
            continue
        out[str(p.relative_to(root))] = p.read_bytes() if p.is_file() else "dir"
    return out


def run_one(root: Path, capsys, doc: dict, encoding: str, options: list[str]) -> None:
    text = to_toml(doc)
    try:
        data = text.encode(encoding)
    except UnicodeEncodeError:
        data = text.encode("utf-8", errors="surrogatepass")
    (root / "design.toml").write_bytes(data)
    out = root / "out"
    before = snapshot(root, out)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        rc = main(["generate", "pteso_ptsmc", "--design-file", str(root / "design.toml"), "--out", str(out), *options])
    finally:
        os.chdir(cwd)
    _, err = capsys.readouterr()
    event(f"exit {rc}")
    assert rc in (0, 1, 2), (rc, err, text)
    assert "Traceback" not in err and "internal error" not in err, err
    errors = [ln for ln in err.splitlines() if not ln.startswith("pt-codegen: warning:")]
    if rc == 2:
        assert len(errors) == 1 and errors[0].startswith("pt-codegen: error: "), err
    if rc == 0:
        assert any((p / "manifest.json").is_file() for p in out.iterdir())
    assert snapshot(root, out) == before  # nothing outside --out touched


OPTIONS = st.sampled_from([[], [], ["--discretization", "rk4"], ["--precision", "single"], ["--strict"]])


def _fuzz(tmp_path_factory, capsys, doc, encoding, options) -> None:
    root = tmp_path_factory.mktemp("fuzz")
    (root / "neighbour").mkdir()
    (root / "neighbour" / "keep.txt").write_text("the user's")
    run_one(root, capsys, doc, encoding, options)


@pytest.mark.long
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(doc=design_docs(), encoding=st.sampled_from(ENCODINGS), options=OPTIONS)
def test_any_design_file_exits_0_1_or_2_and_touches_nothing_outside_out(tmp_path_factory, capsys, doc, encoding, options):
    _fuzz(tmp_path_factory, capsys, doc, encoding, options)


@pytest.mark.slow
@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(doc=design_docs(), encoding=st.sampled_from(ENCODINGS), options=OPTIONS)
def test_any_design_file_many_examples(tmp_path_factory, capsys, doc, encoding, options):
    _fuzz(tmp_path_factory, capsys, doc, encoding, options)
