"""Sampled-data maps taken from the generated step itself (:func:`pt_codegen.lowering.discretize.build_step`).

The step's statement list is inlined into closed-form next-state expressions.  Two maps:

* the observer error map: the Jacobian of (xh1, xh2, xh3)_next with respect to (xh1, xh2, xh3),
  the command u held as an independent input (u reaches the plant and the observer alike, so it
  drops out of the estimation error), at a time after max(T1, T2), i.e. at the largest gain;
* the sampled closed loop: the step's next state together with the plant (2) discretized exactly
  under zero-order hold (from :func:`pt_codegen.model.plant.extended_matrices`), u now computed by the
  step from (y, v, xh); linearised at the origin (reference and disturbance zero), with the tanh
  of the control law at its slope at s = 0 (tanh' = 1) or with no incremental gain (tanh' = 0,
  the regime a chattering, saturating tanh puts the loop in).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.ir.statements import Branch, StepProgram
from pt_codegen.model.plant import extended_matrices
from pt_codegen.model.schemes import get_scheme


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def linearise(prog: StepProgram, point: dict[sp.Symbol, float], seeds: dict[sp.Symbol, np.ndarray],
              transform=None) -> tuple[dict[sp.Symbol, object], dict[sp.Symbol, np.ndarray]]:
    """Values and gradients of every statement of ``prog`` at ``point`` (forward mode).

    ``seeds`` gives the gradient of each independent symbol (state, or a statement target held
    as an input: its statement is then skipped).  ``transform`` rewrites each expression first."""
    val = dict(point)
    grad = dict(seeds)

    def run(body) -> None:
        for a in body:
            if isinstance(a, Branch):  # the step computes only the arm its condition selects
                run(a.then if bool(a.cond.xreplace(val)) else a.orelse)
                continue
            if a.target in seeds:
                continue
            expr = transform(a.expr) if transform else a.expr
            value = expr.xreplace(val)
            if isinstance(expr, (sp.logic.boolalg.BooleanFunction, sp.core.relational.Relational)):
                val[a.target] = value  # a condition (CSE'd Piecewise test): no gradient
                continue
            val[a.target] = float(value)
            g = None
            for f in expr.free_symbols:
                if f in grad:
                    # sign()/Max() of the implicit law's Newton start: their distributions at a
                    # switching point carry no slope of the converged root
                    part = float(sp.diff(expr, f).replace(sp.DiracDelta, lambda *a: sp.Integer(0)).xreplace(val))
                    g = part * grad[f] if g is None else g + part * grad[f]
            if g is not None:
                grad[a.target] = g

    run(prog.body)
    return val, grad


def numbers(prog: StepProgram, t_index: int) -> dict[sp.Symbol, float]:
    """Parameter defaults, folded constants and the sample counter."""
    vals: dict[sp.Symbol, float] = {_sym(k): float(v) for k, v in prog.param_defaults.items()}
    vals.update({c.symbol: float(c.value) for c in prog.constants})
    vals.update({_sym(n): 0.0 for n in prog.cache_fields})  # an empty cache: the gains are computed
    vals.update({_sym(f.name): 0.0 for f in prog.state if f.ctype == "double" and f.name not in prog.cache_fields})
    vals[_sym(prog.tick)] = t_index
    return vals


def horizon_tick(design: Design, prog: StepProgram) -> int:
    """A sample index k with k*Ts past max(T1, T2) (where every Gamma is constant)."""
    h = float(prog.time_horizon.xreplace({_sym(k): v for k, v in prog.param_defaults.items()}))
    return int(math.ceil(h / design.Ts)) + 1


@dataclass(frozen=True)
class ErrorMap:
    method: str
    jacobian: np.ndarray
    spectral_radius: float
    rho: float  # the gain at which it was taken
    reads_v: bool  # the observer update depends on the measured velocity input v


def observer_error_map(design: Design, method: str, prog: StepProgram | None = None) -> ErrorMap:
    """Jacobian of the observer update w.r.t. the observer state at the largest gain
    (``prog``: the design's step for ``method``, built when not given)."""
    scheme = get_scheme(design.scheme)
    prog = prog or build_step(design, method)
    u = prog.outputs_map[prog.u_field]
    xh = [_sym(n) for n in scheme.STATE]
    point = numbers(prog, horizon_tick(design, prog))
    point.update({x: 0.0 for x in xh})
    point.update({f: 0.0 for f in (_sym(i.name) for i in prog.inputs)})
    point[u] = 0.0
    n = len(xh)
    eye = np.eye(n + 1)  # the last direction is the measured velocity v (when an input)
    seeds = {x: eye[i] for i, x in enumerate(xh)}
    seeds[u] = np.zeros(n + 1)  # held: an input of the map, not a function of xh
    if _sym("v") in point:
        seeds[_sym("v")] = eye[n]
    val, grad = linearise(prog, point, seeds)
    G = np.array([grad.get(prog.next_state[s_], np.zeros(n + 1)) for s_ in scheme.STATE])
    J = G[:, :n]
    rho = float(val.get(prog.outputs_map["rho"], float("nan")))
    reads_v = bool(np.any(G[:, n] != 0))
    return ErrorMap(method, J, float(max(abs(np.linalg.eigvals(J)))), rho, reads_v)


@dataclass(frozen=True)
class ClosedLoopMap:
    method: str
    tanh_slope: int
    jacobian: np.ndarray
    spectral_radius: float


def loop_state(design: Design, prog: StepProgram) -> list[str]:
    """The step's state beyond the observer that the closed loop carries: every real state field
    but the caches (u_prev: the applied command with a delay; s_pred of the implicit law)."""
    scheme = get_scheme(design.scheme)
    return [f.name for f in prog.state if f.ctype == "double" and f.name not in scheme.STATE
            and f.name not in prog.cache_fields]


def closed_loop_map(design: Design, method: str, tanh_slope: int, prog: StepProgram | None = None,
                    plant_gain: float = 1.0) -> ClosedLoopMap:
    """Jacobian of (x1, x2, xh, step state)_next of plant (exact ZOH) + generated step, at the
    origin; the plant is driven by u, or by u_prev with a computation delay; its b0 is
    ``plant_gain`` times the model's."""
    scheme = get_scheme(design.scheme)
    prog = prog or build_step(design, method)
    xh = [_sym(n) for n in scheme.STATE]
    extra = loop_state(design, prog)
    y, v = _sym("y"), _sym("v")
    n = 2 + len(xh) + len(extra)
    eye = np.eye(n)
    point = numbers(prog, horizon_tick(design, prog))
    point.update({f: 0.0 for f in (_sym(i.name) for i in prog.inputs)})  # origin, zero reference
    point.update({x: 0.0 for x in xh})
    seeds = {y: eye[0], v: eye[1]}  # y = x1(t_k), v = x2(t_k)
    seeds.update({x: eye[2 + i] for i, x in enumerate(xh)})
    seeds.update({_sym(name): eye[2 + len(xh) + i] for i, name in enumerate(extra)})
    w = sp.Integer(tanh_slope)
    _, grad = linearise(prog, point, seeds, transform=lambda e: e.replace(sp.tanh, lambda a: w * a))
    applied = _sym("u_prev") if design.delay else prog.outputs_map[prog.u_field]
    du = grad.get(applied, np.zeros(n))
    a0, a1, b0 = (design.param(k) for k in ("a0", "a1", "b0"))
    Ae, Be = extended_matrices(sp.Float(a0), sp.Float(a1), sp.Float(b0 * plant_gain))
    aug = np.zeros((3, 3))
    aug[:2, :2] = np.array(Ae[:2, :2], dtype=float)
    aug[:2, 2] = np.array(Be[:2, 0], dtype=float).ravel()
    E = scipy.linalg.expm(aug * design.Ts)  # [[Phi, Gamma], [0, 1]]: ZOH of (x1, x2) with u held
    rows = [E[i, 0] * eye[0] + E[i, 1] * eye[1] + E[i, 2] * du for i in range(2)]
    rows += [_next_grad(prog, grad, s_, n)
             for s_ in list(scheme.STATE) + extra]
    J = np.array(rows)
    return ClosedLoopMap(method, tanh_slope, J, float(max(abs(np.linalg.eigvals(J)))))


def _next_grad(prog: StepProgram, grad: dict, name: str, n: int) -> np.ndarray:
    """Gradient of the next value of state field ``name``."""
    return grad.get(prog.next_state[name], np.zeros(n))
