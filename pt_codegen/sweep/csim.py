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

import functools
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

from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.toolchain.harness import c_api
from pt_codegen.model import signals
from pt_codegen.toolchain.build import build_module, private_cache
from pt_codegen.model.plant import plant_rhs
from pt_codegen.design.design import Design
from pt_codegen.backends.c.literals import float_literal
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.lowering.nodes import Let, Return, Var
from pt_codegen.lowering.ops import Lowerer
from pt_codegen.sweep.cstage import stage_cdef, stage_functions, stage_source

#: Columns of a run's trace, in order.
TRACE = ("t", "x1", "x2", "xd", "u", "dhat", "d", "status")
#: The scenario struct's members: true plant, initial state, signal parameters, noise.
#: da0, da1, db0: true plant minus the controller's model (the recorded d is the lumped
#: disturbance the model sees, as simulate_sampled records it).
SCENARIO_FIELDS = ("a0", "a1", "b0", "da0", "da1", "db0", "x1_0", "x2_0", "noise_std")
#: A run counts as diverged (and stops) once |x1| exceeds this or a state is not finite [um].
DIVERGED_UM = 1.0e6


#: The C templates of the batch simulator (``sim.c.j2``) and of its stage (``stage.c.j2``).
TEMPLATES = templates_dir("sweep")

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


#: Runs advanced together, sample by sample (their plant sub-steps are independent, so the CPU
#: overlaps them; each run's arithmetic is exactly that of a run alone).
LANES = 8


def sim_cdef(m: dict) -> str:
    """cffi declarations of the batch simulator (after the step's own)."""
    fields = " ".join(f"double {n};" for n in SCENARIO_FIELDS)
    pa = m["structs"]["params"]["type"]
    return (f"typedef struct {{ {fields} uint64_t noise_seed; }} ptc_sweep_scenario;\n"
            f"void ptc_sweep_batch(int32_t m, const {pa} *p, const ptc_sweep_scenario *s, int32_t n, int32_t substeps,\n"
            "                     const double *ref, const double *dist, double *trace, int32_t *done);\n"
            "void ptc_sweep_noise(uint64_t seed, int32_t n, double *z);")


def sim_source(m: dict, plant: tuple[str, str], delay: int = 0) -> str:
    """C source of the batch simulator (templates/sim.c.j2) for the design of manifest ``m``;
    ``plant``: the C bodies of x1' and x2' (:func:`plant_code`); ``delay``: the design's
    computation delay in samples (1: the command computed at t_k is applied from t_k+1, as in
    simulate_sampled)."""
    has_prev = any(f["name"] == "u_prev" for f in m["structs"]["state"]["fields"])
    return render_template(TEMPLATES, "sim.c.j2", **c_api(m), lanes=LANES, fields=SCENARIO_FIELDS, f1=plant[0],
                           f2=plant[1], trace=TRACE, ts=float_literal(float(m["Ts"])), has_prev=has_prev,
                           delay=delay, diverged_um=DIVERGED_UM, diverged=float_literal(DIVERGED_UM))


@dataclass(frozen=True)
class Sources:
    """Everything a worker needs to build the simulator of one generated design."""

    manifest: dict
    header: str
    source: str
    plant: tuple[str, str]
    delay: int = 0
    stage: str = ""  # C of the stage's equations (cstage.stage_functions): also build the stage's entry point

    def sim_cdef(self) -> str:
        return sim_cdef(self.manifest) + ("\n" + stage_cdef(self.manifest) if self.stage else "")

    def sim_source(self) -> str:
        text = sim_source(self.manifest, self.plant, self.delay)
        if self.stage:
            text += stage_source(self.manifest, self.stage, len(TRACE), float_literal(DIVERGED_UM))
        return text

    @functools.cached_property
    def key(self) -> str:
        """The hash of everything built (computed once: every batch looks its simulator up by it)."""
        text = self.header + self.source + self.sim_source()
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @classmethod
    def from_dir(cls, gen_dir: Path, manifest: dict, design: Design, stage: bool = False) -> "Sources":
        """The sources of the design generated in ``gen_dir``; ``stage``: with the simulated
        stage's entry point (``--plant stage``)."""
        f = manifest["files"]
        return cls(manifest, (gen_dir / f["header"]).read_text(encoding="utf-8"),
                   (gen_dir / f["source"]).read_text(encoding="utf-8"), plant_code(design), design.delay,
                   stage_functions() if stage else "")


def _compile(src: Sources, where: Path, modname: str, so: Path) -> None:
    """Write the step's sources into ``where`` and link the step (strict flags) with the batch
    simulator into ``so``, through the same builder as every cffi module of the project."""
    m = src.manifest
    (where / m["files"]["header"]).write_text(src.header, encoding="utf-8")
    (where / m["files"]["source"]).write_text(src.source, encoding="utf-8")
    build_module(m, where, modname, so, "gcc", ["-O2", "-fPIC"], extra_cdef=src.sim_cdef(),
                 extra_source=src.sim_source(), glue_flags=("-std=c99", "-ffp-contract=off", "-O3"))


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

    def _params(self, params: list[dict[str, float]]):
        p = self.ffi.new(self._pa_type.replace(" *", f"[{len(params)}]"))
        for i, pv in enumerate(params):
            p[i] = self._default
            for k, v in pv.items():
                setattr(p[i], k, v)
        return p

    def noise(self, seed: int, n: int) -> np.ndarray:
        """The standard normals of the sensor-noise stream ``seed`` for n samples: what a run
        with that noise seed adds (times its noise_std) to the measured position."""
        z = np.empty(n)
        self.lib.ptc_sweep_noise(seed & 0xFFFFFFFFFFFFFFFF, n, self.ffi.from_buffer("double[]", z))
        return z

    def stage_batch(self, params: list[dict[str, float]], stages: list[dict[str, float]], noise: np.ndarray | None,
                    ref: np.ndarray, n: int, substeps: int) -> tuple[np.ndarray, np.ndarray]:
        """Simulate len(params) runs on the simulated stage (a build with ``stage``): ``stages``
        (:func:`.cstage.struct_values` per run), ``noise`` (runs x n standard normals, or None),
        ``ref`` (the reference table of :func:`signal_tables`).  Returns traces and ``done``."""
        m = len(params)
        s = self.ffi.new(f"ptc_sweep_stage[{m}]")
        for i, sv in enumerate(stages):
            for k, v in sv.items():
                setattr(s[i], k, v)
        trace = np.empty((m, n, len(TRACE)))
        done = np.empty(m, dtype=np.int32)
        z = self.ffi.NULL if noise is None else self.ffi.from_buffer("double[]", np.ascontiguousarray(noise))
        self.lib.ptc_sweep_stage_batch(m, self._params(params), s, n, substeps, self.ffi.from_buffer("double[]", ref),
                                       z, self.ffi.from_buffer("double[]", trace), self.ffi.from_buffer("int32_t[]", done))
        return trace, done

    def batch(self, params: list[dict[str, float]], scenarios: list[dict[str, float]],
              seeds: list[int], tables: tuple[np.ndarray, np.ndarray], n: int,
              substeps: int = 10) -> tuple[np.ndarray, np.ndarray]:
        """Simulate len(params) runs sharing the signal ``tables`` (:func:`signal_tables`):
        ``params`` (step params by field name, over the design's defaults), ``scenarios`` (true
        plant, x1_0, x2_0, noise_std), ``seeds`` (sensor noise).  Returns the traces (runs x n x
        8; rows past ``done`` undefined) and ``done`` (samples simulated per run)."""
        m = len(params)
        p = self._params(params)
        s = self.ffi.new(f"ptc_sweep_scenario[{m}]")
        for i, (sv, seed) in enumerate(zip(scenarios, seeds)):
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


def noise_stream(design: Design, seed: int, n: int) -> np.ndarray:
    """The batch simulator's sensor-noise stream ``seed`` (n standard normals) for ``design``:
    what a sweep's run with that noise seed draws (:meth:`BatchSim.noise`)."""
    from pt_codegen.toolchain.build import load_manifest
    from pt_codegen.toolchain.steppers import generated_dir_for

    gen = generated_dir_for(design)
    return BatchSim(Sources.from_dir(gen, load_manifest(gen), design)).noise(seed, n)
