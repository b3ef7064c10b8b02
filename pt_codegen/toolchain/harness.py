"""Standalone C drivers for a generated design: a replay harness and a long-run closed loop.

Both are small C programs written from the manifest (the generated header gives the types), so
the generated step runs in its own process: under AddressSanitizer/UBSan without preloading
anything into Python, or at full -O2 speed for hours of simulated time.

* :func:`replay` feeds a recorded input sequence to the step and returns every status,
  output and state, to be compared with the Python reference (the back-to-back check).
* :func:`longrun_source` is a closed loop with the exact ZOH discretization of the nominal
  plant (2), a sinusoidal reference and disturbance, measurement noise and periodic glitches;
  it checks a bounded state and no NaN, and reports.
"""
from __future__ import annotations

import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.toolchain.build import compile_object, find_compiler

SANITIZE_FLAGS = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]


TEMPLATES = templates_dir("c")


def c_api(m: dict) -> dict:
    """What a C driver of the step takes from manifest ``m``: the header, the type and function
    names, the default parameters, the real type and the fields ((name, type) of outputs and state)."""
    s = m["structs"]
    return {
        "header": m["files"]["header"], "state_t": s["state"]["type"], "params_t": s["params"]["type"],
        "input_t": s["input"]["type"], "output_t": s["output"]["type"], "params_default": s["params"]["default"],
        "init": m["functions"]["init"], "step": m["functions"]["step"],
        "real": m["precision"],  # the manifest holds the C type
        "inputs": [f["name"] for f in s["input"]["fields"]],
        "outputs": [(f["name"], f["type"]) for f in s["output"]["fields"]],
        "state": [(f["name"], f["type"]) for f in s["state"]["fields"]],
    }


def replay_source(m: dict) -> str:
    """C source of the replay harness (templates/replay.c.j2): stdin = doubles, one record of the
    inputs per step; stdout = per step an int32 status, the outputs and the state, as doubles."""
    return render_template(TEMPLATES, "replay.c.j2", **c_api(m))


def build_driver(gen_dir: Path, source: str, work: Path, flags: list[str], compiler: str = "gcc",
                 name: str = "driver") -> Path:
    """Compile the design (strict flags plus ``flags``) and ``source`` into ``work/name``."""
    gen_dir, work = Path(gen_dir), Path(work)
    work.mkdir(parents=True, exist_ok=True)
    cc = find_compiler(compiler)
    obj = compile_object(gen_dir, work / f"{name}_step.o", compiler, flags)
    src = work / f"{name}.c"
    src.write_text(source, encoding="utf-8")
    exe = work / name
    cmd = [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", *flags, "-I", str(gen_dir), str(src), str(obj), "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return exe


@dataclass
class Replay:
    statuses: list[int]
    outputs: list[dict[str, float]]
    states: list[dict[str, float]]
    stderr: str
    returncode: int


def replay(exe: Path, m: dict, inputs: list[dict[str, float]], timeout: float = 120.0) -> Replay:
    """Run the replay harness on ``inputs``; a sanitizer finding gives a nonzero return code
    and its report in ``stderr``."""
    a = c_api(m)
    out_names = [n for n, _ in a["outputs"]]
    data = b"".join(struct.pack(f"<{len(a['inputs'])}d", *(r[n] for n in a["inputs"])) for r in inputs)
    res = subprocess.run([str(exe)], input=data, capture_output=True, timeout=timeout)
    nres = len(a["outputs"]) + len(a["state"])
    size = 4 + 8 * nres
    statuses, outputs, states = [], [], []
    blob = res.stdout
    for off in range(0, len(blob) - size + 1, size):
        statuses.append(struct.unpack_from("<i", blob, off)[0])
        vals = struct.unpack_from(f"<{nres}d", blob, off + 4)
        outputs.append(dict(zip(out_names, vals)))
        states.append({n: (int(v) if t != "float" and t != "double" else v) for (n, t), v in zip(a["state"], vals[len(out_names):])})
    return Replay(statuses, outputs, states, res.stderr.decode(errors="replace"), res.returncode)


def sanitizers_available(compiler: str = "gcc") -> str | None:
    """None when ``compiler`` can build and run an ASan+UBSan program here, else why not."""
    cc = shutil.which(compiler)
    if cc is None:
        return f"{compiler} not installed"
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "t.c"
        src.write_text("int main(void) { return 0; }\n")
        res = subprocess.run([cc, *SANITIZE_FLAGS, str(src), "-o", str(Path(tmp) / "t")], capture_output=True, text=True)
        if res.returncode != 0:
            return f"{compiler} cannot link -fsanitize=address,undefined: {res.stderr.strip()[:200]}"
        run = subprocess.run([str(Path(tmp) / "t")], capture_output=True, text=True)
        if run.returncode != 0:
            return f"an ASan program does not run here: {run.stderr.strip()[:200]}"
    return None


def longrun_source(m: dict, plant: dict, steps: int, report_every: int) -> str:
    """C source of a closed loop over ``steps`` samples (templates/longrun.c.j2; see the module docstring).

    ``plant``: ``phi`` (2x3, rows x1, x2 over (x1, x2, d)) and ``bd`` (2) of the exact ZOH of
    (2) at Ts; ``xd`` = (amplitude, offset, period in samples, phase), ``d`` = (amplitude,
    period in samples, phase); ``noise`` (um, uniform); ``glitch_every`` (a NaN measurement,
    and, offset by half, an out-of-range one); ``bounds`` for |xh1|, |xh2|, |xh3| and ``e1_bound`` for |e1| =
    |x1 - xd|, both checked from ``settle_steps`` on (the maxima printed are over that span).
    The periodic signals are tables over one period indexed by the sample index modulo the
    period, so they do not lose precision over 8.64e8 samples and cost no libm call.
    """
    f = lambda x: repr(float(x))  # noqa: E731
    xa, xo, xp, xph = plant["xd"]
    da, dp, dph = plant["d"]
    b = plant["bounds"]
    lit = {"ts": m["Ts"], "xa": xa, "xo": xo, "xp": xp, "xph": xph, "da": da, "dp": dp, "dph": dph,
           "noise": plant["noise"], "e1_bound": plant["e1_bound"], **{f"bound_{k}": b[k] for k in ("xh1", "xh2", "xh3")}}
    return render_template(
        TEMPLATES, "longrun.c.j2", **c_api(m), steps=steps, report_every=report_every, xp=xp, dp=dp,
        settle=plant["settle_steps"], glitch_every=plant["glitch_every"], lit={k: f(v) for k, v in lit.items()},
        phi=[[f(x) for x in row] for row in plant["phi"]], bd=[f(x) for x in plant["bd"]],
    )
