"""Where FLT_EVAL_METHOD != 0 the generated C either refuses to compile or, with the documented
opt-in macro, gives values within the stated ulp bounds; where contraction is on by default
(clang), the source's #pragma STDC FP_CONTRACT OFF keeps the reference's bits.

The targets are real: s390x (gcc -std=c99: float evaluated in double, FLT_EVAL_METHOD 1) and
i686 with -mfpmath=387 (FLT_EVAL_METHOD 2: the x87's 64-bit significand), built statically with
Debian's cross compilers and run under qemu-user; skipped with a reason where they are missing
(.ci/run installs them)."""
from __future__ import annotations

import math
import shutil
import struct
import subprocess
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.backends.c import ALLOW_EXCESS_PRECISION
from pt_codegen.toolchain.build import SINGLE_FLAGS, STRICT_FLAGS
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.lowering.elementary.expand import ACCURACY, expansion
from pt_codegen.lowering.elementary.names import NAMES
from pt_codegen.lowering.elementary.ops import Seq
from pt_codegen.lowering.nodes import LReturn, Var

#: precision -> (compiler, its target flags, qemu-user runner): a target where FLT_EVAL_METHOD != 0.
TARGETS = {"single": ("s390x-linux-gnu-gcc", [], "qemu-s390x", ">"),
           "double": ("i686-linux-gnu-gcc", ["-mfpmath=387"], "qemu-i386", "<")}
HOW = "apt-get install gcc-s390x-linux-gnu gcc-i686-linux-gnu qemu-user (.ci/run does)"


def _tools(precision: str) -> tuple[str, list[str], str, str]:
    cc, flags, runner, order = TARGETS[precision]
    for tool in (cc, runner):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed: {HOW}")
    return cc, flags, runner, order


def _functions_source(precision: str) -> str:
    """The generated elementary functions as the C printer prints them, and a main that reads
    (function index, x) records from stdin and writes the results, in the target's types."""
    real = "float" if precision == "single" else "double"
    out = ["#include <math.h>", "#include <stdbool.h>", "#include <stdio.h>"]
    for n in NAMES:
        body = expansion(n, Var("x", real), real)
        body = [*body, LReturn(Var(body[-1].target, real))]
        out += [f"static {real} ptc_{n}(const {real} x)", "{", *CPrinter(precision == "single", "X", exact=True).lines(body), "}"]
    table = ", ".join(f"ptc_{n}" for n in NAMES)
    out += [f"static {real} (*const fns[{len(NAMES)}])({real}) = {{{table}}};",
            "int main(void)", "{", f"    {real} x;", "    int k;",
            "    while (fread(&k, sizeof k, 1, stdin) == 1 && fread(&x, sizeof x, 1, stdin) == 1) {",
            f"        const {real} y = fns[k](x);",
            "        if (fwrite(&y, sizeof y, 1, stdout) != 1) { return 1; }", "    }", "    return 0;", "}"]
    return "\n".join(out) + "\n"


def _points(name: str, precision: str) -> np.ndarray:
    """Arguments the functions get in the steps (|x| up to 20) and around their switch points."""
    rng = np.random.default_rng(19)
    mags = 2.0 ** rng.uniform(-20, 4.3, 300)
    x = np.concatenate([[0.3, 1.0, -1.0, 0.5625, 2.0, 0.0], np.where(rng.random(300) < 0.5, -mags, mags)])
    return x.astype(np.float32 if precision == "single" else np.float64)


def _max_ulp(name: str, precision: str, x: np.ndarray, y: np.ndarray) -> float:
    """Largest |y - f(x)| / ulp(f(x)) against mpmath at 40 digits."""
    p = 24 if precision == "single" else 53
    worst = 0.0
    with mp.workdps(40):
        for a, b in zip(x, y):
            exact = getattr(mp, name)(mp.mpf(float(a)))
            if exact == 0:
                worst = max(worst, 0.0 if b == 0 else math.inf)
                continue
            ulp = mp.mpf(2) ** (mp.floor(mp.log(abs(exact), 2)) - p + 1)
            worst = max(worst, float(abs(mp.mpf(float(b)) - exact) / ulp))
    return worst


def _run(tmp_path: Path, precision: str, extra: list[str]) -> dict[str, float] | str:
    """Build and run the functions on the target: name -> max ulp error, or the compiler's error."""
    cc, tflags, runner, order = _tools(precision)
    real = "f" if precision == "single" else "d"
    src = tmp_path / "fns.c"
    src.write_text(_functions_source(precision), encoding="utf-8")
    warn = [f for f in STRICT_FLAGS + (SINGLE_FLAGS if precision == "single" else []) if f != "-Wdouble-promotion"]
    res = subprocess.run([cc, *tflags, *warn, "-O2", *extra, "-static", str(src), "-o", str(tmp_path / "fns")],
                         capture_output=True, text=True)
    if res.returncode != 0:
        return res.stderr
    xs = {n: _points(n, precision) for n in NAMES}
    data = b"".join(struct.pack(f"{order}i{real}", k, float(v)) for k, n in enumerate(NAMES) for v in xs[n])
    out = subprocess.run([runner, str(tmp_path / "fns")], input=data, capture_output=True, timeout=120).stdout
    ys = np.array(struct.unpack(f"{order}{len(out) // struct.calcsize(real)}{real}", out))
    got, i = {}, 0
    for n in NAMES:
        got[n] = _max_ulp(n, precision, xs[n], ys[i:i + len(xs[n])])
        i += len(xs[n])
    return got


@pytest.mark.parametrize("precision", ["single", "double"])
def test_elementary_functions_within_their_bounds_under_excess_precision(tmp_path, precision):
    """s390x float32 (-std=c99: FLT_EVAL_METHOD 1) and i686 -mfpmath=387 double (2): every
    generated function within its stated ulp bound of mpmath (the rounding steps are
    assignments, which gcc rounds under -fexcess-precision=standard, implied by -std=c99)."""
    got = _run(tmp_path, precision, [])
    assert isinstance(got, dict), got
    for n, ulps in got.items():
        assert ulps <= ACCURACY[precision][n], (n, ulps)


@pytest.mark.parametrize("precision", ["single", "double"])
def test_unrounded_integer_is_caught_on_the_target(tmp_path, monkeypatch, precision):
    """Planted defect: the rounding step printed inside one expression (as before): on the
    same targets tanh, expm1, sin are wrong by far more than any bound (tanh(1) near 0.6)."""
    monkeypatch.setattr(Seq, "round_integer", lambda self, a, magic, comment="": self.sub(self.add(a, magic), magic, comment))
    from pt_codegen.lowering.elementary import expand
    expand._template.cache_clear()
    try:
        got = _run(tmp_path, precision, [])
    finally:
        expand._template.cache_clear()
    assert isinstance(got, dict), got
    assert min(got[n] for n in ("tanh", "expm1", "sin")) > 1e3, got


@pytest.mark.parametrize("name,precision", [("pteso_ptsmc_sim_a_f32", "single"), ("pteso_ptsmc_sim_a", "double")])
def test_design_refuses_excess_precision_unless_opted_in(tmp_path, name, precision):
    """The committed design does not compile there, and the message names FLT_EVAL_METHOD and
    the opt-in macro; with the macro it compiles."""
    cc, tflags, _, _ = _tools(precision)
    src = GENERATED / name / f"{name}.c"
    flags = [*tflags, *STRICT_FLAGS, "-c", str(src), "-o", str(tmp_path / "x.o")]
    res = subprocess.run([cc, *flags], capture_output=True, text=True)
    assert res.returncode != 0 and "FLT_EVAL_METHOD" in res.stderr and ALLOW_EXCESS_PRECISION in res.stderr, res.stderr
    res = subprocess.run([cc, f"-D{ALLOW_EXCESS_PRECISION}", *flags], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_clang_default_contraction_is_kept_off_by_the_pragma(tmp_path):
    """clang -O3 -march=haswell without -ffp-contract=off (its default contracts a*b + c into
    an FMA, also under -std=c99): the committed design is the reference bit for bit over a
    closed loop; the same source without the pragma is not (so the check can fail)."""
    require_compiler("clang")
    if "fma" not in Path("/proc/cpuinfo").read_text().split():
        pytest.skip("this CPU has no FMA instructions: nothing to contract into")
    from pt_codegen.toolchain.steppers import CStepper, PyStepper

    def run(gen: Path) -> list:
        flags = ["-O3", "-march=haswell", "-ffp-contract=on", "-fPIC"]
        c, py = CStepper(gen, "clang", flags), PyStepper(gen)
        rows = []
        for k in range(400):
            inp = {"y": 0.5 + 0.3 * math.sin(k * 0.05), "v": 3.0 * math.cos(k * 0.05), "xd": 0.5, "xd_dot": 0.0, "xd_ddot": 0.0}
            rows.append((c.step(inp), py.step(inp)))
        return rows

    same = run(GENERATED / "pteso_ptsmc_sim_a")
    assert all(a == b for a, b in same)
    name = "pteso_ptsmc_sim_a"
    copy = tmp_path / name
    shutil.copytree(GENERATED / name, copy)
    text = (copy / f"{name}.c").read_text()
    assert "#pragma STDC FP_CONTRACT OFF" in text
    (copy / f"{name}.c").write_text(text.replace("#pragma STDC FP_CONTRACT OFF", ""))
    assert not all(a == b for a, b in run(copy))
