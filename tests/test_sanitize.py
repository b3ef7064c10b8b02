"""The generated C under AddressSanitizer and UndefinedBehaviorSanitizer.

Default suite: each design's C is linked with a small replay harness built with
-fsanitize=address,undefined -fno-sanitize-recover=all (its own process: nothing to preload
into Python) and fed the back-to-back sequences of `pt-codegen verify` (a closed loop, random
inputs) plus non-finite and out-of-range samples; every status, output and state must equal
the Python reference's bit for bit, and the sanitizers must report nothing.

Slow (make test-sanitize): the pytest back-to-back suite itself, with every cffi module built
with the sanitizers (PT_CODEGEN_SANITIZE) and the ASan runtime preloaded.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import pytest

from conftest import COMMITTED, ROOT, require_compiler
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import design_from_values, load_design
from pt_codegen.toolchain.harness import SANITIZE_FLAGS, build_driver, replay, replay_source, sanitizers_available
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import PyStepper, generated_dir_for
from pt_codegen.verify.backtoback import random_inputs

STEPS = 3000


def require_sanitizers() -> None:
    require_compiler("gcc")
    why = sanitizers_available("gcc")
    if why:
        pytest.skip(f"sanitizers unavailable: {why} (Debian: apt-get install gcc, which ships libasan/libubsan)")


class Recorder:
    """Steps the Python reference in closed loop and records the inputs it was given."""

    def __init__(self, py: PyStepper) -> None:
        self.py, self.inputs, self.seen = py, py.inputs, []

    def reset(self) -> None:
        self.py.reset()

    def step(self, inp):
        self.seen.append(dict(inp))
        return self.py.step(inp)


def back_to_back_inputs(gen_dir) -> list[dict[str, float]]:
    """The closed-loop inputs of the verify run, then random inputs, then bad samples."""
    m = load_manifest(gen_dir)
    d = design_from_values(m["design"], m["preset"], m["design_values"], str(gen_dir))
    rec = Recorder(PyStepper(gen_dir))
    simulate_sampled(d, t_end=STEPS * d.Ts, stepper=rec)
    names = rec.inputs
    seq = rec.seen + random_inputs(names, STEPS, seed=1)
    good = dict(seq[-1])
    for bad in (math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324):
        for n in names:
            seq += [dict(good, **{n: bad}), good]
    return seq


def same(a: float, b: float) -> bool:
    return (a != a and b != b) or (a == b and math.copysign(1, a) == math.copysign(1, b))


def sanitized_dirs():
    d = load_design("pteso_ptsmc", "sim-b")
    return list(COMMITTED) + [generated_dir_for(d.with_values(design__discretization="rk4", design__precision="single"))]


@pytest.mark.parametrize("gen_dir", sanitized_dirs(), ids=lambda p: p.name)
def test_sanitized_c_matches_reference(gen_dir, tmp_path):
    """ASan+UBSan build, 3000 closed-loop + 3000 random + 84 bad samples: no sanitizer report,
    exit 0, and statuses, outputs and states equal to the Python reference's (bit for bit;
    same statements, same order, same libm)."""
    require_sanitizers()
    m = load_manifest(gen_dir)
    exe = build_driver(gen_dir, replay_source(m), tmp_path, SANITIZE_FLAGS + ["-O1"], name="replay")
    seq = back_to_back_inputs(gen_dir)
    r = replay(exe, m, seq)
    assert r.returncode == 0 and "runtime error" not in r.stderr and "Sanitizer" not in r.stderr, r.stderr[-2000:]
    assert len(r.statuses) == len(seq)
    py = PyStepper(gen_dir)
    py.reset()
    for k, inp in enumerate(seq):
        status, out = py.step(inp)
        assert status == r.statuses[k], k
        assert all(same(r.outputs[k][n], out[n]) for n in out), (k, r.outputs[k], out)
        st = py.state()
        assert all(same(float(r.states[k][n]), float(st[n])) for n in st), (k, r.states[k], st)
    assert {0, 1} <= set(r.statuses)


@pytest.mark.parametrize("plant, finding", [
    ("{ volatile int i = 3; int a[3] = {0, 1, 2}; const int *q = a; status += q[i]; }", "AddressSanitizer"),
    ("{ volatile int big = 2147483647; status += big + (int)(tick % 2u) + 1; }", "signed integer overflow"),
])
def test_sanitizers_catch_a_planted_bug(tmp_path, plant, finding):
    """The check can fail: the same harness on a copy of sim-a with an out-of-bounds read, or a
    signed overflow, planted in the step aborts with the sanitizer's report."""
    require_sanitizers()
    src_dir = ROOT / "generated" / "pteso_ptsmc_sim_a"
    gen = tmp_path / "gen"
    shutil.copytree(src_dir, gen)
    m = load_manifest(gen)
    c = gen / m["files"]["source"]
    text = c.read_text()
    c.write_text(plant_in_step(text, plant))
    exe = build_driver(gen, replay_source(m), tmp_path / "b", SANITIZE_FLAGS + ["-O0", "-Wno-error"], name="replay")
    r = replay(exe, m, [{n: 0.5 for n in ("y", "v", "xd", "xd_dot", "xd_ddot")}] * 3)
    assert r.returncode != 0 and finding in r.stderr, r.stderr[-2000:]


def plant_in_step(text: str, code: str) -> str:
    """``text`` with ``code`` planted just before the step function's ``return status;`` (the
    step is the file's last function; init and the parameter checks return a status too)."""
    anchor = "    return status;\n}"
    head, sep, tail = text.rpartition(anchor)
    assert sep and "_step(" in head[head.rfind("\nint "):], "the step function is not the last one"
    return f"{head}    {code}\n{anchor}{tail}"


def sanitized_env() -> dict[str, str]:
    asan = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True, check=True).stdout.strip()
    return dict(os.environ, PT_CODEGEN_SANITIZE="address,undefined", LD_PRELOAD=asan,
                ASAN_OPTIONS="detect_leaks=0:abort_on_error=1", UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1",
                PYTHONPATH=str(ROOT))


@pytest.mark.slow
def test_back_to_back_suite_under_sanitizers(tmp_path):
    """The pytest back-to-back suite (verify, behaviour, properties, precision) with every cffi
    module built with -fsanitize=address,undefined (PT_CODEGEN_SANITIZE) and libasan preloaded
    passes; and in that same setting a planted out-of-bounds read kills the process with
    ASan's report (so the sanitizers were really in the loop)."""
    require_sanitizers()
    env = sanitized_env()
    env["TMPDIR"] = str(tmp_path)  # fresh build cache: modules are rebuilt with the sanitizers
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/test_verify.py",
                          "tests/test_behaviour.py", "tests/test_properties.py", "tests/test_precision.py"],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    gen = tmp_path / "planted"
    shutil.copytree(ROOT / "generated" / "pteso_ptsmc_sim_a", gen)
    c = gen / "pteso_ptsmc_sim_a.c"
    c.write_text(plant_in_step(c.read_text(), "{ volatile int i = 3; int a[3] = {0, 1, 2}; const int *q = a; status += q[i]; }"))
    code = ("import sys; from pt_codegen.toolchain.steppers import CStepper\n"
            f"s = CStepper({str(gen)!r}, cflags=['-O0', '-fPIC', '-Wno-error'])\n"
            "s.step({'y': 0.5, 'v': 0.0, 'xd': 0.5, 'xd_dot': 0.0, 'xd_ddot': 0.0})\nprint('not caught')\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode != 0 and "AddressSanitizer" in res.stderr and "not caught" not in res.stdout, res.stderr[-2000:]
