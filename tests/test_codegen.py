"""Generated code: strict compilation, API shape, no mutable globals, determinism."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from conftest import COMMITTED, GENERATED, ROOT, require_compiler
from printing_helpers import check_literals_round_trip
from pt_codegen.toolchain.build import STRICT_FLAGS, load_manifest, strict_flags

ALLOWED_TYPES = {"double", "float", "int32_t", "uint32_t", "uint64_t"}


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_compiles_clean_under_strict_flags(committed_dir, compiler, tmp_path):
    """gcc and clang, -std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow at -O0
    and -O2: no diagnostics at all."""
    cc = require_compiler(compiler)
    m = load_manifest(committed_dir)
    for opt in ("-O0", "-O2"):
        res = subprocess.run([cc, *strict_flags(m), opt, "-c", str(committed_dir / m["files"]["source"]),
                              "-o", str(tmp_path / "x.o")], capture_output=True, text=True)
        assert res.returncode == 0 and res.stderr == "", res.stderr


def test_no_mutable_globals_and_only_allowed_headers(committed_dir, tmp_path):
    """The object has no writable data (.data/.bss symbols) and the sources include only
    <math.h>, <stdint.h> and their own header; no dynamic memory."""
    cc = require_compiler("gcc")
    m = load_manifest(committed_dir)
    src = (committed_dir / m["files"]["source"]).read_text()
    hdr = (committed_dir / m["files"]["header"]).read_text()
    includes = set(re.findall(r"#include\s+([<\"][^>\"]+[>\"])", src + hdr))
    # <string.h>: memcpy, the key of the parameter check cache (no allocation, no globals);
    # <float.h>: FLT_EVAL_METHOD, for the refusal of excess precision (macros only)
    # <stdbool.h>: bool, the truth values (MISRA C:2012 10.3, 14.4: essentially Boolean)
    assert includes == {"<float.h>", "<math.h>", "<stdbool.h>", "<stdint.h>", "<string.h>", f'"{m["files"]["header"]}"'}
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", src)
    obj = tmp_path / "x.o"
    subprocess.run([cc, *STRICT_FLAGS, "-O2", "-c", str(committed_dir / m["files"]["source"]), "-o", str(obj)], check=True)
    syms = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    writable = [line for line in syms.splitlines() if re.match(r"^\S+\s+[bBdD]\s", line)]
    assert writable == []
    assert re.search(rf"\sR\s{m['structs']['params']['default']}$", syms, re.M)


def test_manifest_describes_the_api(committed_dir):
    """manifest.json lists files, functions and the four structs with scalar field types in
    declaration order, and the header declares exactly those fields."""
    m = load_manifest(committed_dir)
    assert {"design", "preset", "Ts", "precision", "discretization", "files", "functions", "structs"} <= set(m)
    hdr = (committed_dir / m["files"]["header"]).read_text()
    for kind in ("state", "params", "input", "output"):
        s = m["structs"][kind]
        body = re.search(r"typedef struct \{\n((?:(?!typedef).)*?)\} " + s["type"] + ";", hdr, re.S).group(1)
        declared = re.findall(r"^\s+(\w+) (\w+);", body, re.M)
        assert declared == [(f["type"], f["name"]) for f in s["fields"]]
        assert all(f["type"] in ALLOWED_TYPES for f in s["fields"])
    assert m["structs"]["params"]["default"] == f"{m['name']}_default_params"
    names = [f["name"] for f in m["structs"]["input"]["fields"]]
    assert names[0] == "y" and names[-3:] == ["xd", "xd_dot", "xd_ddot"]
    assert ("v" in names) == (m["velocity"] == "measured")
    outs = [f["name"] for f in m["structs"]["output"]["fields"]]
    assert {"u", "xhat1", "xhat2", "dhat", "s", "e1"} <= set(outs)


def test_literals_round_trip(committed_dir):
    """Every constant of the manifest, and every entry of a printed array, parses back to the
    same number in the C and the Python (:func:`printing_helpers.check_literals_round_trip`)."""
    check_literals_round_trip(committed_dir)


def _regenerate_all(out, hashseed: str) -> None:
    code = (
        "import json, pathlib, sys\n"
        "from pt_codegen.design.design import design_from_values\n"
        "from pt_codegen.codegen.emit import generate\n"
        "from pt_codegen.commands.generate import margin_notes, margin_summary\n"
        "for m in sys.argv[2:]:\n"
        "    man = json.loads(pathlib.Path(m).read_text())\n"
        "    d = design_from_values(man['design'], man['preset'], man['design_values'], m)\n"
        "    generate(d, sys.argv[1], notes=margin_notes(margin_summary(d)))  # as pt-codegen generate\n"
    )
    env = dict(os.environ, PYTHONHASHSEED=hashseed)
    subprocess.run([sys.executable, "-c", code, str(out), *[str(p / "manifest.json") for p in COMMITTED]],
                   check=True, env=env, cwd=ROOT)


# Two hash seeds, both compared with the committed files: 12345 in the default suite, 0 under -m long
# (the same check; one seed other than the one generated/ was written under is enough to see it).
@pytest.mark.parametrize("hashseed", [pytest.param("0", marks=pytest.mark.long), "12345"])
def test_generated_is_up_to_date_and_deterministic(tmp_path, hashseed):
    """Regenerating every committed design (from its manifest's values) gives byte-identical
    files, under two different PYTHONHASHSEEDs.  Fix: `make generated`."""
    _regenerate_all(tmp_path, hashseed)
    for d in COMMITTED:
        new = tmp_path / d.name
        assert sorted(p.name for p in new.iterdir()) == sorted(p.name for p in d.iterdir())
        for f in d.iterdir():
            assert (new / f.name).read_bytes() == f.read_bytes(), f"{d.name}/{f.name} differs: run `make generated`"


def test_manifest_matches_preset_values():
    """The committed designs carry their preset's values (not stale ones)."""
    from pt_codegen.design.design import load_design

    for d in COMMITTED:
        m = json.loads((d / "manifest.json").read_text())
        fresh = load_design(m["design"], m["preset"])
        if m["precision"] == "float":
            fresh = fresh.with_values(design__precision="single")
        if fresh.name == m["name"]:
            assert m["design_values"] == {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(fresh.values.items())}


def test_committed_designs_present():
    assert {p.name for p in COMMITTED} >= {"pteso_ptsmc_sim_a", "pteso_ptsmc_sim_b", "pteso_ptsmc_exp"}
    assert GENERATED.is_dir()
