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

from pt_codegen.backends.c.build import compile_object, find_compiler

SANITIZE_FLAGS = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]


def _api(m: dict) -> dict:
    s = m["structs"]
    return {
        "hdr": m["files"]["header"], "st": s["state"]["type"], "pa": s["params"]["type"],
        "in": s["input"]["type"], "out": s["output"]["type"], "def": s["params"]["default"],
        "init": m["functions"]["init"], "step": m["functions"]["step"],
        "real": "float" if m["precision"] == "float" else "double",
        "inputs": [f["name"] for f in s["input"]["fields"]],
        "outputs": [f["name"] for f in s["output"]["fields"]],
        "state": [(f["name"], f["type"]) for f in s["state"]["fields"]],
    }


def replay_source(m: dict) -> str:
    """C source of the replay harness: stdin = doubles, one record of the inputs per step;
    stdout = per step an int32 status, the outputs and the state, as doubles."""
    a = _api(m)
    set_in = "\n".join(f"        in.{n} = ({a['real']})rec[{i}];" for i, n in enumerate(a["inputs"]))
    put = "\n".join(f"        res[{i}] = (double)out.{n};" for i, n in enumerate(a["outputs"]))
    k = len(a["outputs"])
    put += "\n" + "\n".join(f"        res[{k + i}] = (double)st.{n};" for i, (n, _) in enumerate(a["state"]))
    nres = k + len(a["state"])
    return f"""/* replay harness, written by pt_codegen.backends.c.harness */
#include <stdint.h>
#include <stdio.h>
#include "{a['hdr']}"

int main(void)
{{
    {a['st']} st;
    {a['pa']} p = {a['def']};
    {a['in']} in;
    {a['out']} out;
    double rec[{len(a['inputs'])}];
    double res[{nres}];
    {a['init']}(&st, &p);
    while (fread(rec, sizeof rec, 1, stdin) == 1) {{
{set_in}
        const int32_t status = (int32_t){a['step']}(&st, &p, &in, &out);
{put}
        if (fwrite(&status, sizeof status, 1, stdout) != 1 || fwrite(res, sizeof res, 1, stdout) != 1) {{
            return 3;
        }}
    }}
    return 0;
}}
"""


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
    a = _api(m)
    data = b"".join(struct.pack(f"<{len(a['inputs'])}d", *(r[n] for n in a["inputs"])) for r in inputs)
    res = subprocess.run([str(exe)], input=data, capture_output=True, timeout=timeout)
    nres = len(a["outputs"]) + len(a["state"])
    size = 4 + 8 * nres
    statuses, outputs, states = [], [], []
    blob = res.stdout
    for off in range(0, len(blob) - size + 1, size):
        statuses.append(struct.unpack_from("<i", blob, off)[0])
        vals = struct.unpack_from(f"<{nres}d", blob, off + 4)
        outputs.append(dict(zip(a["outputs"], vals)))
        states.append({n: (int(v) if t != "float" and t != "double" else v) for (n, t), v in zip(a["state"], vals[len(a["outputs"]):])})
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
    """C source of a closed loop over ``steps`` samples (see the module docstring).

    ``plant``: ``phi`` (2x3, rows x1, x2 over (x1, x2, d)) and ``bd`` (2) of the exact ZOH of
    (2) at Ts; ``xd`` = (amplitude, offset, period in samples, phase), ``d`` = (amplitude,
    period in samples, phase); ``noise`` (um, uniform); ``glitch_every`` (a NaN measurement,
    and, offset by half, an out-of-range one); ``bounds`` for |xh1|, |xh2|, |xh3| and ``e1_bound`` for |e1| =
    |x1 - xd|, both checked from ``settle_steps`` on (the maxima printed are over that span).
    The periodic signals are tables over one period indexed by the sample index modulo the
    period, so they do not lose precision over 8.64e8 samples and cost no libm call.
    """
    a = _api(m)
    r = a["real"]
    measured = "v" in a["inputs"]
    f = lambda x: repr(float(x))  # noqa: E731
    phi, bd = plant["phi"], plant["bd"]
    xa, xo, xp, xph = plant["xd"]
    da, dp, dph = plant["d"]
    b = plant["bounds"]
    settle = plant["settle_steps"]
    v_line = f"        in.v = ({r})x2;\n" if measured else ""
    return f"""/* long-run closed loop, written by pt_codegen.backends.c.harness */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include "{a['hdr']}"

static const double TWO_PI = 6.283185307179586;
static double sin_x[{xp}], cos_x[{xp}], sin_d[{dp}];

int main(void)
{{
    {a['st']} st;
    {a['pa']} p = {a['def']};
    {a['in']} in;
    {a['out']} out;
    double x1 = 0.0, x2 = 0.0;
    uint64_t rng = 88172645463325252ull;
    uint64_t k, n_bad = 0, n_expected_bad = 0, n_unexpected = 0, n_nonfinite = 0, n_bound = 0;
    double max_xh[3] = {{0.0, 0.0, 0.0}}, max_u = 0.0, max_e1 = 0.0, max_x1 = 0.0;
    const double w = TWO_PI / ({f(xp)} * {f(m['Ts'])});
    for (k = 0; k < {xp}ull; ++k) {{
        sin_x[k] = sin(TWO_PI * (double)k / {f(xp)} + {f(xph)});
        cos_x[k] = cos(TWO_PI * (double)k / {f(xp)} + {f(xph)});
    }}
    for (k = 0; k < {dp}ull; ++k) {{
        sin_d[k] = sin(TWO_PI * (double)k / {f(dp)} + {f(dph)});
    }}
    {a['init']}(&st, &p);
    for (k = 0; k < {steps}ull; ++k) {{
        const double sx = sin_x[k % {xp}ull], cx = cos_x[k % {xp}ull];
        const double xd = {f(xa)} * sx + {f(xo)};
        const double d = {f(da)} * sin_d[k % {dp}ull];
        double y, noise;
        int glitch = 0;
        int status;
        rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
        noise = {f(plant['noise'])} * ((double)(rng >> 11) / 9007199254740992.0 - 0.5) * 2.0;
        y = x1 + noise;
        if (k % {plant['glitch_every']}ull == {plant['glitch_every'] - 1}ull) {{ y = NAN; glitch = 1; }}
        if (k % {plant['glitch_every']}ull == {plant['glitch_every'] // 2}ull) {{ y = 1.0e6; glitch = 1; }}
        in.y = ({r})y;
{v_line}        in.xd = ({r})xd;
        in.xd_dot = ({r})({f(xa)} * w * cx);
        in.xd_ddot = ({r})(-{f(xa)} * w * w * sx);
        status = {a['step']}(&st, &p, &in, &out);
        if (status != 0) {{ ++n_bad; }}
        if (glitch) {{ ++n_expected_bad; if (status != 1) {{ ++n_unexpected; }} }}
        else if (status != 0) {{ ++n_unexpected; }}
        if (!(isfinite((double)st.xh1) && isfinite((double)st.xh2) && isfinite((double)st.xh3) && isfinite((double)out.u))) {{ ++n_nonfinite; }}
        if (k >= {settle}ull) {{
            if (fabs((double)st.xh1) > max_xh[0]) max_xh[0] = fabs((double)st.xh1);
            if (fabs((double)st.xh2) > max_xh[1]) max_xh[1] = fabs((double)st.xh2);
            if (fabs((double)st.xh3) > max_xh[2]) max_xh[2] = fabs((double)st.xh3);
            if (fabs((double)out.u) > max_u) max_u = fabs((double)out.u);
            if (fabs(x1) > max_x1) max_x1 = fabs(x1);
            if (fabs(x1 - xd) > max_e1) max_e1 = fabs(x1 - xd);
            if (fabs((double)st.xh1) > {f(b['xh1'])} || fabs((double)st.xh2) > {f(b['xh2'])} || fabs((double)st.xh3) > {f(b['xh3'])}) {{ ++n_bound; }}
        }}
        {{
            const double u = (double)out.u;
            const double nx1 = {f(phi[0][0])} * x1 + {f(phi[0][1])} * x2 + {f(phi[0][2])} * d + {f(bd[0])} * u;
            const double nx2 = {f(phi[1][0])} * x1 + {f(phi[1][1])} * x2 + {f(phi[1][2])} * d + {f(bd[1])} * u;
            x1 = nx1;
            x2 = nx2;
        }}
        if ((k + 1) % {report_every}ull == 0) {{
            printf("progress %llu max_e1 %.6g max_xh3 %.6g\\n", (unsigned long long)(k + 1), max_e1, max_xh[2]);
            fflush(stdout);
        }}
    }}
    printf("steps %llu\\n", (unsigned long long)k);
    printf("rejected %llu\\nglitches %llu\\nunexpected_status %llu\\nnonfinite %llu\\nout_of_bound %llu\\n",
           (unsigned long long)n_bad, (unsigned long long)n_expected_bad, (unsigned long long)n_unexpected,
           (unsigned long long)n_nonfinite, (unsigned long long)n_bound);
    printf("max_xh1 %.9g\\nmax_xh2 %.9g\\nmax_xh3 %.9g\\nmax_u %.9g\\nmax_x1 %.9g\\nmax_e1 %.9g\\n",
           max_xh[0], max_xh[1], max_xh[2], max_u, max_x1, max_e1);
    printf("final_tick %llu\\nfinal_xh1 %.9g\\nfinal_xh2 %.9g\\nfinal_xh3 %.9g\\n", (unsigned long long)st.tick,
           (double)st.xh1, (double)st.xh2, (double)st.xh3);
    return (n_unexpected == 0 && n_nonfinite == 0 && n_bound == 0 && max_e1 <= {f(plant['e1_bound'])}) ? 0 : 1;
}}
"""
