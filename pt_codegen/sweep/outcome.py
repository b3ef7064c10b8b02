"""What a run showed (its metrics, from the trace) and what the gain conditions predicted.

:func:`batch_metrics` computes the figures of many runs at once from their traces; it is the one
metrics code of a sweep, applied alike to the batch simulator's traces and to a
:func:`pt_codegen.simulate.simulate_sampled` run (:func:`run_trace`), so the two are compared on
equal terms.  Each figure follows :mod:`pt_codegen.metrics` (windows t >= t0 to within 1e-12 s):

* ``max_e1_after_T2``: max |x1 - xd| for t >= T2; ``max_dtilde_after_T1``: max |d - d_hat|, t >= T1;
* ``flip_fraction_after_T2``: the fraction of consecutive command increments after T2 whose
  product is negative (1 at Nyquist chattering; the ``du_alternation`` of the conditions report);
* ``tv_u_after_T2``: total variation of u over t >= T2; ``u_peak``: max |u|;
* ``bad_status_samples``: samples whose step returned a nonzero status; ``diverged``: the plant
  left |x1| <= 1e6 um (or a state became non-finite), the run stopped there (its figures are over
  the samples before).

:class:`Verdicts` evaluates :func:`pt_codegen.conditions.check_design` (the rows that can gate)
on a run's controller design, once per distinct design.
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from ..conditions import UNCHECKED, check_design, has_conditions
from ..design import Design
from .csim import TRACE

METRICS = ("max_e1_after_T2", "max_dtilde_after_T1", "flip_fraction_after_T2", "tv_u_after_T2", "u_peak",
           "bad_status_samples", "diverged")
#: A run "chatters" when more than this fraction of its command increments after T2 alternate.
CHATTER_FLIP = 0.5
_EPS = 1e-12
_COL = {n: i for i, n in enumerate(TRACE)}


def _masked_max(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.max(np.where(mask, np.abs(x), -np.inf), axis=1)
    return np.where(np.any(mask, axis=1), out, np.nan)


def batch_metrics(trace: np.ndarray, done: np.ndarray, T1: np.ndarray, T2: np.ndarray) -> dict[str, np.ndarray]:
    """The figures of ``len(done)`` runs: ``trace`` runs x samples x columns (:data:`TRACE`), rows
    at or past ``done`` ignored; ``T1``, ``T2`` per run."""
    m, n, _ = trace.shape
    col = lambda name: trace[:, :, _COL[name]]  # noqa: E731
    t, u = col("t"), col("u")
    valid = np.arange(n)[None, :] < np.asarray(done)[:, None]
    after2 = valid & (t >= np.asarray(T2)[:, None] - _EPS)
    after1 = valid & (t >= np.asarray(T1)[:, None] - _EPS)
    du = np.diff(u, axis=1)
    inc = after2[:, :-1] & valid[:, 1:]  # increments between two samples of the window
    pair = inc[:, :-1] & inc[:, 1:]
    flips = np.sum(pair & (du[:, 1:] * du[:, :-1] < 0), axis=1)
    npair = np.sum(pair, axis=1)
    return {
        "max_e1_after_T2": _masked_max(col("x1") - col("xd"), after2),
        "max_dtilde_after_T1": _masked_max(col("d") - col("dhat"), after1),
        "flip_fraction_after_T2": np.where(npair > 0, flips / np.maximum(npair, 1), np.nan),
        "tv_u_after_T2": np.sum(np.where(inc, np.abs(du), 0.0), axis=1),
        "u_peak": _masked_max(u, valid),
        "bad_status_samples": np.sum(valid & (col("status") != 0), axis=1).astype(np.int64),
        "diverged": np.asarray(done) < n,
    }


def run_trace(run, status: np.ndarray | None = None) -> np.ndarray:
    """A :class:`pt_codegen.simulate.Run` as a 1 x samples x columns trace."""
    cols = {"t": run.t, "x1": run.x1, "x2": run.x2, "xd": run.xd, "u": run.u, "dhat": run.dhat, "d": run.d,
            "status": np.zeros_like(run.t) if status is None else status}
    return np.stack([cols[c] for c in TRACE], axis=1)[None]


def _resolvable(expr: sp.Basic) -> bool:
    return isinstance(expr, sp.core.relational.Relational) and all(
        isinstance(s, sp.Symbol) for s in expr.free_symbols)


#: ``auto`` evaluates every row (``all``) when a grid has at most this many distinct controller
#: designs, else only the closed-form rows (``closed``): a full report costs about 0.3 s per design.
AUTO_MAX_DESIGNS = 256
MODES = ("auto", "all", "closed", "none")


class Verdicts:
    """The gating conditions of each run's controller design.

    ``all``: :func:`pt_codegen.conditions.check_design` (the rows that can gate), once per distinct
    design; ``closed``: only the rows whose symbolic form is a relation between design numbers,
    evaluated per run from that relation (microseconds); ``none``: no columns."""

    def __init__(self, base: Design, mode: str = "all") -> None:
        self.mode = mode if has_conditions(base.scheme) else "none"
        self._cache: dict[tuple, dict[str, bool | None]] = {}
        rows = check_design(base, full=False).rows if self.mode != "none" else ()
        rows = tuple(r for r in rows if r.status != UNCHECKED)
        self._forms = {r.key: r.symbolic for r in rows if r.symbolic is not None and _resolvable(r.symbolic)
                       and {s.name for s in r.symbolic.free_symbols} <= set(bare_values(base))}
        #: the rows checkable on the base design (the sweep's columns)
        self.rows = rows if self.mode == "all" else tuple(r for r in rows if r.key in self._forms)
        self.keys = tuple(r.key for r in self.rows)
        self._fns = {k: (sorted(f.free_symbols, key=lambda s_: s_.name), sp.lambdify(
            sorted(f.free_symbols, key=lambda s_: s_.name), f, modules="math")) for k, f in self._forms.items()}

    def __call__(self, design: Design) -> dict[str, bool | None]:
        if self.mode == "closed":
            vals = bare_values(design)
            return {k: bool(fn(*(vals[s_.name] for s_ in syms))) for k, (syms, fn) in self._fns.items()}
        key = tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in design.values.items()))
        if key not in self._cache:
            got = {r.key: r.status for r in check_design(design, full=False).rows}
            self._cache[key] = {k: (None if got.get(k, UNCHECKED) == UNCHECKED else got[k] == "holds") for k in self.keys}
        return self._cache[key]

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
