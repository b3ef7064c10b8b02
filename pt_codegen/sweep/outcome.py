"""What a run showed (its metrics, from the trace) and what the gain conditions predicted.

:func:`run_metrics` computes the figures of a run from its trace; it is the one metrics code of
a sweep, applied alike to the batch simulator's traces and to a
:func:`pt_codegen.sim.simulate.simulate_sampled` run (:func:`run_trace`), so the two are compared on
equal terms.  Each figure follows :mod:`pt_codegen.sim.metrics` (windows t >= t0 to within 1e-12 s):

* ``max_e1_after_T2``: max |x1 - xd| for t >= T2; ``max_dtilde_after_T1``: max |d - d_hat|, t >= T1;
* ``flip_fraction_after_T2``: the fraction of consecutive command increments after T2 whose
  product is negative (1 at Nyquist chattering; the ``du_alternation`` of the conditions report);
  nan when fewer than three samples are after T2;
* ``tv_u_after_T2``: total variation of u over t >= T2; ``u_peak``: max |u|;
* every windowed figure is nan when its window holds no sample (a run that diverged before it);
* ``bad_status_samples``: samples whose step returned a nonzero status; ``diverged``: the plant
  left |x1| <= 1e6 um (or a state became non-finite), the run stopped there (its figures are over
  the samples before).

:class:`Verdicts` evaluates :func:`pt_codegen.analysis.conditions.check_design` (the rows that can gate)
on a run's controller design, once per distinct design.
"""
from __future__ import annotations

import json
import math

import numpy as np
import sympy as sp

from pt_codegen.core.derivations import cached_on_disk, module_key
from pt_codegen.model.schemes import get_scheme
from pt_codegen.sim import metrics
from pt_codegen.analysis.conditions import UNCHECKED, check_design, has_conditions
from pt_codegen.design.design import Design
from pt_codegen.sweep.csim import TRACE

METRICS = ("max_e1_after_T2", "max_dtilde_after_T1", "flip_fraction_after_T2", "tv_u_after_T2", "u_peak",
           "bad_status_samples", "diverged")
#: The unit of each metric column (results.parquet's field metadata, summary.md).
UNITS = {"max_e1_after_T2": "um", "max_dtilde_after_T1": "um/s^2", "flip_fraction_after_T2": "1",
         "tv_u_after_T2": "V", "u_peak": "V", "bad_status_samples": "samples", "diverged": "",
         "scenario.x0.1": "um", "scenario.x0.2": "um/s", "sim.noise_std": "um"}
#: A run "chatters" when more than this fraction of its command increments after T2 alternate.
CHATTER_FLIP = 0.5
_COL = {n: i for i, n in enumerate(TRACE)}


def _peak_in(x: np.ndarray, mask: np.ndarray) -> float:
    return metrics.peak(x[mask]) if mask.any() else math.nan


def run_metrics(trace: np.ndarray, T1: float, T2: float, diverged: bool, masks=None) -> dict[str, float]:
    """The figures of one run from its trace (samples x :data:`TRACE` columns, up to where it
    stopped), with :mod:`pt_codegen.sim.metrics`; ``masks``: the windows t >= T1, t >= T2 of its
    samples when known (:func:`pt_codegen.sim.metrics.window_mask`)."""
    c = {name: trace[:, i] for name, i in _COL.items()}
    t, u = c["t"], c["u"]
    m1, m2 = masks or (metrics.window_mask(t, T1, None), metrics.window_mask(t, T2, None))
    u2 = u[m2]
    du = np.diff(u2)
    pairs = du[1:] * du[:-1]
    return {
        "max_e1_after_T2": _peak_in(c["x1"] - c["xd"], m2),
        "max_dtilde_after_T1": _peak_in(c["d"] - c["dhat"], m1),
        "flip_fraction_after_T2": float(np.mean(pairs < 0)) if pairs.size else math.nan,
        "tv_u_after_T2": metrics.total_variation(u2) if u2.size else math.nan,  # nan: an empty window, as the others
        "u_peak": metrics.peak(u) if u.size else math.nan,
        "bad_status_samples": int(np.count_nonzero(c["status"])),
        "diverged": bool(diverged),
    }


def batch_metrics(trace: np.ndarray, done: np.ndarray, T1: np.ndarray, T2: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`run_metrics` of ``len(done)`` runs: ``trace`` runs x samples x columns, rows at or
    past ``done`` ignored; ``T1``, ``T2`` per run."""
    n = trace.shape[1]
    masks: dict[tuple, tuple] = {}
    rows = []
    for r in range(len(done)):
        key = (int(done[r]), float(T1[r]), float(T2[r]))
        if key not in masks:  # every run's t is k*Ts: the windows repeat
            t = trace[r, :done[r], _COL["t"]]
            masks[key] = (metrics.window_mask(t, T1[r], None), metrics.window_mask(t, T2[r], None))
        rows.append(run_metrics(trace[r, :done[r]], T1[r], T2[r], done[r] < n, masks[key]))
    return {name: np.array([row[name] for row in rows]) for name in METRICS}


def run_trace(run, status: np.ndarray | None = None) -> np.ndarray:
    """A :class:`pt_codegen.sim.simulate.Run` as a 1 x samples x columns trace."""
    cols = {"t": run.t, "x1": run.x1, "x2": run.x2, "xd": run.xd, "u": run.u, "dhat": run.dhat, "d": run.d,
            "status": np.zeros_like(run.t) if status is None else status}
    return np.stack([cols[c] for c in TRACE], axis=1)[None]


def _resolvable(expr: sp.Basic) -> bool:
    return isinstance(expr, sp.core.relational.Relational) and all(
        isinstance(s, sp.Symbol) for s in expr.free_symbols)


def gating_rows(design: Design) -> tuple:
    """The rows of :func:`pt_codegen.analysis.conditions.check_design` that can gate, for
    ``design``: computed once per design and code version, then read from the derivation cache
    (a report takes seconds of SymPy; every sweep of the same design needs it again).  A scheme
    outside the package is not cached (:func:`pt_codegen.core.derivations.module_key`)."""
    scheme = module_key(get_scheme(design.scheme))
    values = {k: list(v) if isinstance(v, tuple) else v for k, v in design.values.items()}
    key = None if scheme is None else json.dumps(
        {"rows": "gating", "scheme": scheme, "p": design.preset, "v": values}, sort_keys=True)
    # the stored expressions are canonical already: rebuilt as they are, not evaluated again
    # (a relation such as lambda_min(P) > 0 would otherwise be refused as a comparison)
    return cached_on_disk(key, lambda: tuple(check_design(design, full=False).rows),
                          load_context=lambda: sp.evaluate(False))


#: ``auto`` evaluates every row (``all``) when the runs have at most this many distinct controller
#: designs, else ``closed``: a full report costs seconds of SymPy per design (5.9 s for sim-a, cold;
#: read from the disk cache after).
AUTO_MAX_DESIGNS = 16
MODES = ("auto", "all", "closed", "none")
#: Why ``closed`` mode leaves out a row that neither is a relation between design numbers nor is
#: evaluated per run by :mod:`.gainrows`.
LEFT_OUT = ("a numerical evaluation inside the full report (seconds of SymPy per design), not lifted out for "
            "per-run evaluation: --conditions all evaluates it per distinct controller design")


class Verdicts:
    """The gating conditions of each run's controller design.

    ``distinct``: how many distinct controller designs the runs have; ``true_plant``: whether
    the runs' true a0 or b0 is swept apart from the model (:mod:`.gainrows`).
    ``variants``: the controller design of each build (build key -> design; the base design
    alone when nothing folded is swept): the columns are the rows checkable on any of them, in
    report order, and a row applies to a run only when its build's report has it (the implicit
    and the explicit law have different rows).  ``all``: :func:`pt_codegen.analysis.conditions.check_design`
    (the rows that can gate) once per distinct design; ``closed``: the rows whose symbolic form
    is a relation between design numbers, evaluated per run from that relation (microseconds),
    and the gain-dependent rows of :mod:`.gainrows` on the step each run runs (up to
    ``gainrows.MAX_DESIGNS`` distinct designs); ``none``: no columns.  Every row left out is in
    :attr:`left_out` with its reason."""

    def __init__(self, variants: dict[tuple, Design], mode: str = "all", distinct: float = 1,
                 true_plant: bool = False) -> None:
        first = next(iter(variants.values()))
        self.mode = mode if has_conditions(first.scheme) else "none"
        self._cache: dict[tuple, dict[str, bool | None]] = {}
        rows: dict[str, object] = {}
        self._applies: dict[tuple, frozenset[str]] = {}
        self._forms: dict[str, sp.Relational] = {}
        for build, design in variants.items():
            got = [r for r in gating_rows(design) if r.status != UNCHECKED] if self.mode != "none" else []
            self._applies[build] = frozenset(r.key for r in got)
            names = set(bare_values(design))
            for r in got:
                rows.setdefault(r.key, r)
                if (r.symbolic is not None and _resolvable(r.symbolic)
                        and {s_.name for s_ in r.symbolic.free_symbols} <= names):
                    self._forms.setdefault(r.key, r.symbolic)
        #: the per-run rows of :mod:`.gainrows` (closed mode), None when not evaluated
        self.gain = None
        #: row -> why ``closed`` mode leaves it out (for summary.md)
        self.left_out: dict[str, str] = {}
        wanted = self.mode == "closed" or (self.mode == "all" and true_plant)
        per_run = self._gain_rows(variants, rows, distinct, true_plant) if wanted else set()
        #: the columns: rows checkable on some build's design
        self.rows = tuple(r for k, r in rows.items() if self.mode == "all" or k in self._forms or k in per_run)
        self.keys = tuple(r.key for r in self.rows)
        for k in rows:
            if k not in self.keys:
                self.left_out.setdefault(k, LEFT_OUT)
        self._compile()

    def _gain_rows(self, variants: dict[tuple, Design], rows: dict, distinct: float, true_plant: bool) -> set[str]:
        """The rows of :mod:`.gainrows` this sweep evaluates per run (``rows`` gains the
        true-plant row); why not in :attr:`left_out` when there are too many designs.  In ``all``
        mode only the true-plant row (the report of each design has the others); the true-plant
        row only when the runs' true plant differs from the model (``true_plant``: a0 or b0 swept)."""
        from pt_codegen.sweep import gainrows  # noqa: PLC0415 (the analysis it needs: only when used)

        def wanted(k: str) -> bool:
            return true_plant if k == gainrows.TRUE_PLANT else self.mode == "closed"

        per = {b: frozenset(k for k in gainrows.applies(d) if wanted(k)) for b, d in variants.items()}
        keys = {k for v in per.values() for k in v if k in rows or k == gainrows.TRUE_PLANT}
        if any(gainrows.TRUE_PLANT in gainrows.applies(d) for d in variants.values()):
            self.left_out.update(gainrows.margin_rows_why(true_plant and distinct <= gainrows.MAX_DESIGNS))
        if keys and distinct > gainrows.MAX_DESIGNS:
            why = (f"evaluated per run up to {gainrows.MAX_DESIGNS} distinct controller designs (0.5 to 0.8 s of a "
                   f"worker each: pt_codegen/sweep/gainrows.py); these runs have "
                   + (f"{distinct:g}" if math.isfinite(distinct) else "one per run (a gain drawn from a range)")
                   + ": draw the gains from "
                   "lists of values, or take fewer samples")
            self.left_out.update({k: why for k in sorted(keys)})
            return set()
        if keys:
            for b, d in variants.items():
                if gainrows.TRUE_PLANT in per[b]:
                    rows.setdefault(gainrows.TRUE_PLANT, gainrows.true_plant_row(d))
            self.gain = gainrows.GainRows(variants, frozenset(keys))
            self._applies = {b: self._applies[b] | per[b] for b in self._applies}
        return keys

    def _compile(self) -> None:
        syms = {k: sorted(f.free_symbols, key=lambda s_: s_.name) for k, f in self._forms.items()}
        self._fns = {k: (syms[k], sp.lambdify(syms[k], f, modules="math")) for k, f in self._forms.items()}

    def __getstate__(self) -> dict:  # shipped to Dask workers: no lambdified functions, no cache
        return {k: v for k, v in self.__dict__.items() if k not in ("_fns", "_cache")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._cache = {}
        self._compile()

    def __call__(self, design: Design, build: tuple = (), point: dict | None = None) -> dict[str, bool | None]:
        """The verdicts of a run: its controller design, its build, its swept values (the true
        plant's keys among them; the per-run rows need them)."""
        factors = self._factors(design, point or {}) if self.gain is not None else None
        key = (build, factors) + tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                              for k, v in design.values.items()))
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = self._evaluate(design, self._applies.get(build, frozenset()), build, factors)
        return self._cache[key]

    @staticmethod
    def _factors(design: Design, point: dict) -> tuple[float, float]:
        """The true a0 and b0 of a run over the controller's model."""
        return tuple(float(point.get(f"plant.{k}", design.param(k))) / design.param(k) for k in ("a0", "b0"))

    def _evaluate(self, design: Design, applies: frozenset[str], build: tuple = (),
                  factors: tuple[float, float] | None = None) -> dict[str, bool | None]:
        if self.mode == "none":  # no columns (e.g. a scheme without a condition set): nothing to check
            return {}
        if self.mode == "closed":
            vals = bare_values(design)
            out = {k: (bool(fn(*(vals[s_.name] for s_ in syms))) if k in applies else None)
                   for k, (syms, fn) in self._fns.items() if k in self.keys}
            if self.gain is not None:
                got = self.gain(design, build, factors)
                out.update({k: (got[k] if k in got and k in applies else None) for k in self.keys if k not in out})
            return out
        got = {r.key: r.status for r in gating_rows(design)}
        out = {k: (None if got.get(k, UNCHECKED) == UNCHECKED else got[k] == "holds") for k in self.keys}
        if self.gain is not None:  # the true-plant row: the run's own plant, not the design's report
            out.update({k: v for k, v in self.gain(design, build, factors).items() if k in applies})
        return out

    def closed_forms(self) -> dict[str, sp.Relational]:
        """The rows whose symbolic form is a relation between design numbers only (e.g.
        Ts*(k0*k1 + k2)/(k0*mu2) < 2): their boundary can be drawn exactly."""
        return {k: f for k, f in self._forms.items() if k in self.keys}


def evaluate_relation(rel: sp.Relational, values: dict[str, np.ndarray]) -> np.ndarray:
    """lhs - rhs of ``rel`` over arrays of design numbers by bare name (``Ts``, ``k0``, ...)."""
    syms = sorted(rel.free_symbols, key=lambda s: s.name)
    f = sp.lambdify(syms, rel.lhs - rel.rhs, modules="numpy")
    return np.asarray(f(*(values[s.name] for s in syms)), dtype=float)


def bare_values(design: Design) -> dict[str, float]:
    """The design's numbers by bare name, as :func:`evaluate_relation` reads them."""
    out = {"Ts": design.Ts}
    for path, v in design.values.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out.setdefault(path.split(".", 1)[1], v)
    return out
