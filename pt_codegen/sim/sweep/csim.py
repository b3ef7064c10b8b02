"""The batch simulator in C: the generated step in closed loop with the plant (2), all in C.

One translation unit, written from the design's manifest (the generated header gives the types),
is compiled once per generated design and loaded with cffi; the gains are members of the step's
params struct, the true plant (a0, a1, b0), the initial state and the scenario's signals are
members of a ``ptc_sweep_scenario`` struct and the reference and disturbance are tables, so one
build serves every run of a sweep.

It does what :func:`pt_codegen.sim.simulate.simulate_sampled` does, in the same order and the same
floating-point operations: at t_k = k*Ts the step reads y = x1 (plus optional Gaussian sensor
noise), v = x2 and the reference; its u is held while the plant is integrated with ``substeps``
classical RK4 sub-steps.  The plant's right-hand side is printed from
:func:`pt_codegen.model.plant.plant_rhs` by the project's C printer.  The reference and the disturbance
do not depend on the gains: :func:`signal_tables` evaluates them once per distinct scenario with
the functions the Python simulation uses, at every time it uses them.
"""
from __future__ import annotations

import hashlib
import importlib.util
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.lambdarepr import LambdaPrinter

from pt_codegen.model import signals
from pt_codegen.backends.c.build import build_module, private_cache
from pt_codegen.model.plant import plant_rhs
from pt_codegen.design.design import Design
from pt_codegen.backends.c.literals import float_literal
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.lowering.nodes import Let, Return, Var
from pt_codegen.lowering.ops import Lowerer

#: Columns of a run's trace, in order.
TRACE = ("t", "x1", "x2", "xd", "u", "dhat", "d", "status")
#: The scenario struct's members: true plant, initial state, signal parameters, noise.
#: da0, da1, db0: true plant minus the controller's model (the recorded d is the lumped
#: disturbance the model sees, as simulate_sampled records it).
SCENARIO_FIELDS = ("a0", "a1", "b0", "da0", "da1", "db0", "x1_0", "x2_0", "noise_std")
#: A run counts as diverged (and stops) once |x1| exceeds this or a state is not finite [um].
DIVERGED_UM = 1.0e6


_PLANT_ARGS = ("a0", "a1", "b0", "x1", "x2", "u", "d")


def _summed_in_order(expr: sp.Expr, order: list[sp.Expr], prefix: str) -> list:
    """``Let`` statements computing the sum ``expr`` term by term in ``order`` (left to right:
    each step adds or subtracts one term), the last one named ``prefix``."""
    lets, acc = [], None
    for i, term in enumerate(order):
        name = prefix if i == len(order) - 1 else f"{prefix}_{i}"
        value = term if acc is None else sp.Add(sp.Symbol(acc, real=True), term, evaluate=False)
        lets.append(Let(name, value, "double"))
        acc = name
    if sp.expand(sum(order) - expr) != 0:
        raise RuntimeError(f"the ordered terms {order} do not sum to {expr}")
    return lets


def plant_code(design: Design) -> tuple[str, str]:
    """C bodies of x1' and x2' of the plant (2) (:func:`pt_codegen.model.plant.plant_rhs`), functions of
    the true plant's a0, a1, b0, of x1, x2, u and of the disturbance d, lowered by
    :mod:`pt_codegen.lowering` and printed by the C backend's printer.  The terms of x2' are summed
    in the order in which the Python simulation (:func:`pt_codegen.sim.simulate.plant_function`, a
    SymPy lambdify) sums them, so that both round alike: the sampled loop of a chattering design
    amplifies a difference in the last bit."""
    x1, x2, u, d, a0, a1, b0 = (sp.Symbol(n, real=True) for n in ("x1", "x2", "u", "d", "a0", "a1", "b0"))
    f1, f2 = plant_rhs(x1, x2, u, d, a0, a1, b0)
    _, f2_num = plant_rhs(x1, x2, u, signals.disturbance(design), design.param("a0"), design.param("a1"),
                          design.param("b0"))
    states = {x1, x2, u}
    by_state = {frozenset(t.free_symbols & states): t for t in sp.Add.make_args(f2)}
    order = [by_state[frozenset(t.free_symbols & states)] for t in LambdaPrinter()._as_ordered_terms(f2_num)]
    env = {n: Var(n, "double") for n in _PLANT_ARGS}
    bodies = []
    for name, lets in (("f1", [Let("f1", f1, "double")]), ("f2", _summed_in_order(f2, order, "f2"))):
        ops = Lowerer(env, "double").lower([*lets, Return(name)])
        bodies.append("\n".join(CPrinter(False, "PTC_SWEEP").lines(ops)))
    return bodies[0], bodies[1]


def signal_tables(design: Design, n: int, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference (xd, xd', xd'' per sample) and the disturbance (d(t_k), then d at tj,
    tj + h/2, tj + h per sub-step), evaluated by the very functions and at the very times
    :func:`pt_codegen.sim.simulate.simulate_sampled` evaluates them."""
    ref_f = signals.numeric(signals.reference_derivatives(design))
    dist_f = signals.numeric([signals.disturbance(design)])
    ts = design.Ts
    h = ts / substeps
    ref = np.empty(3 * n)
    dist = np.empty(n * (1 + 3 * substeps))
    w = 1 + 3 * substeps
    for k in range(n):
        t = k * ts
        ref[3 * k:3 * k + 3] = ref_f(t)
        row = [dist_f(t)[0]]
        for j in range(substeps):
            tj = t + j * h
            row += [dist_f(tj)[0], dist_f(tj + h / 2)[0], dist_f(tj + h)[0]]
        dist[k * w:(k + 1) * w] = row
    return ref, dist


def _api(m: dict) -> dict:
    s = m["structs"]
    return {"hdr": m["files"]["header"], "st": s["state"]["type"], "pa": s["params"]["type"],
            "in": s["input"]["type"], "out": s["output"]["type"], "init": m["functions"]["init"],
            "step": m["functions"]["step"], "real": "float" if m["precision"] == "float" else "double",
            "inputs": [f["name"] for f in s["input"]["fields"]]}


#: Runs advanced together, sample by sample (their plant sub-steps are independent, so the CPU
#: overlaps them; each run's arithmetic is exactly that of a run alone).
LANES = 8


def sim_cdef(m: dict) -> str:
    """cffi declarations of the batch simulator (after the step's own)."""
    fields = " ".join(f"double {n};" for n in SCENARIO_FIELDS)
    pa = m["structs"]["params"]["type"]
    return (f"typedef struct {{ {fields} uint64_t noise_seed; }} ptc_sweep_scenario;\n"
            f"void ptc_sweep_batch(int32_t m, const {pa} *p, const ptc_sweep_scenario *s, int32_t n, int32_t substeps,\n"
            "                     const double *ref, const double *dist, double *trace, int32_t *done);")


def sim_source(m: dict, plant: tuple[str, str], delay: int = 0) -> str:
    """C source of the batch simulator for the design of manifest ``m``; ``plant``: the C
    bodies of x1' and x2' (:func:`plant_code`); ``delay``: the design's computation delay in
    samples (1: the command computed at t_k is applied from t_k+1, as in simulate_sampled)."""
    a = _api(m)
    has_prev = any(f["name"] == "u_prev" for f in m["structs"]["state"]["fields"])
    held0 = "(double)st[r].u_prev" if has_prev else "0.0"
    apply = ("u[r] = held[r];\n            held[r] = (double)out.u;" if delay else "u[r] = (double)out.u;")
    r = a["real"]
    ts = float_literal(float(m["Ts"]))
    v_line = f"            in.v = ({r})x2[r];\n" if "v" in a["inputs"] else ""
    fields = "\n".join(f"    double {n};" for n in SCENARIO_FIELDS)
    nt = len(TRACE)
    return f"""/* batch closed-loop simulator, written by pt_codegen.sim.sweep.csim; do not edit */
#include <math.h>
#include <stdint.h>
#include "{a['hdr']}"

#define PTC_LANES {LANES}

typedef struct {{
{fields}
    uint64_t noise_seed;
}} ptc_sweep_scenario;

void ptc_sweep_batch(int32_t m, const {a['pa']} *p, const ptc_sweep_scenario *s, int32_t n, int32_t substeps,
                     const double *ref, const double *dist, double *trace, int32_t *done);

/* x1' and x2' of the plant (2), pt_codegen.model.plant.plant_rhs */
static double ptc_sweep_f1(double a0, double a1, double b0, double x1, double x2, double u, double d)
{{
    (void)a0; (void)a1; (void)b0; (void)x1; (void)x2; (void)u; (void)d;
{plant[0]}
}}

static double ptc_sweep_f2(double a0, double a1, double b0, double x1, double x2, double u, double d)
{{
{plant[1]}
}}

/* splitmix64 and Box-Muller: the sensor noise of one run, from its seed alone */
static uint64_t ptc_sweep_next(uint64_t *x)
{{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}}

static double ptc_sweep_gauss(uint64_t *x)
{{
    const double u1 = ((double)(ptc_sweep_next(x) >> 11) + 1.0) / 9007199254740993.0;
    const double u2 = (double)(ptc_sweep_next(x) >> 11) / 9007199254740992.0;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}}

/* Up to PTC_LANES runs side by side: per sample, each run's step, then the plant sub-steps of
 * all of them.  ref: xd, xd', xd'' per sample; dist: per sample d(t_k), then per sub-step d at
 * tj, tj + h/2, tj + h (pt_codegen.sim.sweep.csim.signal_tables).  trace: per run n rows of {nt}
 * doubles ({', '.join(TRACE)}); done: samples simulated per run (n, or fewer once the plant
 * diverged: |x1| > {DIVERGED_UM:g} um or a state not finite). */
static void ptc_sweep_lanes(int32_t w, const {a['pa']} *p, const ptc_sweep_scenario *s, int32_t n, int32_t substeps,
                            const double *ref, const double *dist, double *trace, int32_t *done)
{{
    const double ts = {ts};
    const double h = ts / (double)substeps;
    {a['st']} st[PTC_LANES];
    {a['in']} in;
    {a['out']} out;
    double x1[PTC_LANES], x2[PTC_LANES], u[PTC_LANES], held[PTC_LANES], a0[PTC_LANES], a1[PTC_LANES], b0[PTC_LANES];
    uint64_t rng[PTC_LANES];
    int live[PTC_LANES];
    int32_t k, j, r;
    for (r = 0; r < w; ++r) {{
        {a['init']}(&st[r], &p[r]);
        x1[r] = s[r].x1_0; x2[r] = s[r].x2_0; u[r] = 0.0; held[r] = {held0};
        a0[r] = s[r].a0; a1[r] = s[r].a1; b0[r] = s[r].b0;
        rng[r] = s[r].noise_seed;
        live[r] = 1;
        done[r] = n;
    }}
    for (k = 0; k < n; ++k) {{
        const double t = (double)k * ts;
        const double *dk = dist + (int64_t)k * (1 + 3 * (int64_t)substeps);
        for (r = 0; r < w; ++r) {{
            double *rec = trace + ((int64_t)r * n + k) * {nt};
            int status;
            if (!live[r]) {{
                continue;
            }}
            in.y = ({r})(s[r].noise_std > 0.0 ? x1[r] + s[r].noise_std * ptc_sweep_gauss(&rng[r]) : x1[r]);
{v_line}            in.xd = ({r})ref[3 * k];
            in.xd_dot = ({r})ref[3 * k + 1];
            in.xd_ddot = ({r})ref[3 * k + 2];
            status = {a['step']}(&st[r], &p[r], &in, &out);
            {apply}
            rec[0] = t; rec[1] = x1[r]; rec[2] = x2[r]; rec[3] = ref[3 * k]; rec[4] = u[r];
            /* the lumped disturbance the controller's model sees (simulate_sampled's record) */
            rec[5] = (double)out.dhat; rec[6] = dk[0] - s[r].da0 * x1[r] - s[r].da1 * x2[r] + s[r].db0 * u[r];
            rec[7] = (double)status;
        }}
        for (j = 0; j < substeps; ++j) {{
            const double d1 = dk[1 + 3 * j], d2 = dk[2 + 3 * j], d4 = dk[3 + 3 * j];
            for (r = 0; r < w; ++r) {{
                const double ka1 = ptc_sweep_f1(a0[r], a1[r], b0[r], x1[r], x2[r], u[r], d1);
                const double kb1 = ptc_sweep_f2(a0[r], a1[r], b0[r], x1[r], x2[r], u[r], d1);
                const double ka2 = ptc_sweep_f1(a0[r], a1[r], b0[r], x1[r] + h / 2 * ka1, x2[r] + h / 2 * kb1, u[r], d2);
                const double kb2 = ptc_sweep_f2(a0[r], a1[r], b0[r], x1[r] + h / 2 * ka1, x2[r] + h / 2 * kb1, u[r], d2);
                const double ka3 = ptc_sweep_f1(a0[r], a1[r], b0[r], x1[r] + h / 2 * ka2, x2[r] + h / 2 * kb2, u[r], d2);
                const double kb3 = ptc_sweep_f2(a0[r], a1[r], b0[r], x1[r] + h / 2 * ka2, x2[r] + h / 2 * kb2, u[r], d2);
                const double ka4 = ptc_sweep_f1(a0[r], a1[r], b0[r], x1[r] + h * ka3, x2[r] + h * kb3, u[r], d4);
                const double kb4 = ptc_sweep_f2(a0[r], a1[r], b0[r], x1[r] + h * ka3, x2[r] + h * kb3, u[r], d4);
                x1[r] += h / 6 * (ka1 + 2 * ka2 + 2 * ka3 + ka4);
                x2[r] += h / 6 * (kb1 + 2 * kb2 + 2 * kb3 + kb4);
            }}
        }}
        for (r = 0; r < w; ++r) {{
            if (live[r] && (!(isfinite(x1[r]) && isfinite(x2[r])) || fabs(x1[r]) > {float_literal(DIVERGED_UM)})) {{
                live[r] = 0;
                done[r] = k + 1;
            }}
            if (!live[r]) {{
                x1[r] = 0.0; x2[r] = 0.0; u[r] = 0.0;
            }}
        }}
    }}
}}

void ptc_sweep_batch(int32_t m, const {a['pa']} *p, const ptc_sweep_scenario *s, int32_t n, int32_t substeps,
                     const double *ref, const double *dist, double *trace, int32_t *done)
{{
    int32_t b;
    for (b = 0; b < m; b += PTC_LANES) {{
        const int32_t w = m - b < PTC_LANES ? m - b : PTC_LANES;
        ptc_sweep_lanes(w, p + b, s + b, n, substeps, ref, dist, trace + (int64_t)b * n * {nt}, done + b);
    }}
}}
"""


@dataclass(frozen=True)
class Sources:
    """Everything a worker needs to build the simulator of one generated design."""

    manifest: dict
    header: str
    source: str
    plant: tuple[str, str]
    delay: int = 0

    @property
    def key(self) -> str:
        text = self.header + self.source + sim_source(self.manifest, self.plant, self.delay)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @classmethod
    def from_dir(cls, gen_dir: Path, manifest: dict, design: Design) -> "Sources":
        f = manifest["files"]
        return cls(manifest, (gen_dir / f["header"]).read_text(encoding="utf-8"),
                   (gen_dir / f["source"]).read_text(encoding="utf-8"), plant_code(design), design.delay)


def _compile(src: Sources, where: Path, modname: str, so: Path) -> None:
    """Write the step's sources into ``where`` and link the step (strict flags) with the batch
    simulator into ``so``, through the same builder as every cffi module of the project."""
    m = src.manifest
    (where / m["files"]["header"]).write_text(src.header, encoding="utf-8")
    (where / m["files"]["source"]).write_text(src.source, encoding="utf-8")
    build_module(m, where, modname, so, "gcc", ["-O2", "-fPIC"], extra_cdef=sim_cdef(m),
                 extra_source=sim_source(m, src.plant, src.delay), glue_flags=("-std=c99", "-ffp-contract=off", "-O3"))


def build(src: Sources):
    """The compiled simulator of ``src``: built once into the user's private cache, keyed by its
    sources (a build is made in a fresh folder and moved into place, so concurrent workers never
    load half a file)."""
    modname = f"_ptc_sweep_{src.manifest['name']}_{src.key}"
    if modname in sys.modules:
        return sys.modules[modname]
    base = private_cache("pt_codegen_sweep")
    so = base / (modname + (sysconfig.get_config_var("EXT_SUFFIX") or ".so"))
    if not so.is_file():
        with tempfile.TemporaryDirectory(dir=base) as tmp:
            _compile(src, Path(tmp), modname, so)
    spec = importlib.util.spec_from_file_location(modname, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sys.modules[modname] = mod
    return mod


class BatchSim:
    """One compiled simulator: ``run(params, scenario, n, substeps) -> trace`` (n x 8 array)."""

    def __init__(self, src: Sources) -> None:
        self.mod = build(src)
        self.ffi, self.lib = self.mod.ffi, self.mod.lib
        m = src.manifest
        self.m = m
        self.param_names = [f["name"] for f in m["structs"]["params"]["fields"]]
        self._pa_type = m["structs"]["params"]["type"] + " *"
        self._default = getattr(self.lib, m["structs"]["params"]["default"])

    def batch(self, params: list[dict[str, float]], scenarios: list[dict[str, float]],
              seeds: list[int], tables: tuple[np.ndarray, np.ndarray], n: int,
              substeps: int = 10) -> tuple[np.ndarray, np.ndarray]:
        """Simulate len(params) runs sharing the signal ``tables`` (:func:`signal_tables`):
        ``params`` (step params by field name, over the design's defaults), ``scenarios`` (true
        plant, x1_0, x2_0, noise_std), ``seeds`` (sensor noise).  Returns the traces (runs x n x
        8; rows past ``done`` undefined) and ``done`` (samples simulated per run)."""
        m = len(params)
        p = self.ffi.new(self._pa_type.replace(" *", f"[{m}]"))
        s = self.ffi.new(f"ptc_sweep_scenario[{m}]")
        for i, (pv, sv, seed) in enumerate(zip(params, scenarios, seeds)):
            p[i] = self._default
            for k, v in pv.items():
                setattr(p[i], k, v)
            for k in SCENARIO_FIELDS:
                setattr(s[i], k, sv.get(k, 0.0))
            s[i].noise_seed = seed & 0xFFFFFFFFFFFFFFFF
        ref, dist = tables
        trace = np.empty((m, n, len(TRACE)))
        done = np.empty(m, dtype=np.int32)
        self.lib.ptc_sweep_batch(m, p, s, n, substeps, self.ffi.from_buffer("double[]", ref),
                                 self.ffi.from_buffer("double[]", dist), self.ffi.from_buffer("double[]", trace),
                                 self.ffi.from_buffer("int32_t[]", done))
        return trace, done
