"""Boundaries of the loop as deployed, predicted from the generated step itself (issue 18, item 4).

The step's lowered statement list (``prog.body``: the list the CasADi step function evaluates)
is linearised by :func:`pt_codegen.analysis.conditions.sampled.linearise` in the steady phase
(t past max(T1, T2), every Gamma constant), at the origin, tanh' = 1: the gradient of the
command u and of the step's next state with respect to (y = x1, v = x2, the observer state, the
step's other real state).  The loop is closed with the exact zero-order hold of the TRUE plant
(2) (a0, b0 scaled by factors; a1 the model's) and with the command applied ``tau`` samples
after it is computed, tau = n + phi (0 <= phi < 1): over a sample the plant sees u_(k-n-1) for
phi*Ts, then u_(k-n); a FIFO of the last n + 1 commands is part of the loop's state.  With
tau = design.delay the loop is the one the code was generated for.

From the spectral radius rho of that map (stable and free of a growing alternation while
rho < 1):

* the b0 and a0 intervals: the factors, from 1 down and up, where rho first reaches 1
  (bisected to :data:`RTOL`);
* the delay margin: the smallest tau >= 0 away from the planned delay at which rho reaches 1,
  on each side (the loop tolerates an unplanned one-sample delay when the late side exceeds 1).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import sympy as sp

from pt_codegen.analysis.conditions.model import Condition, fmt, status_of
from pt_codegen.analysis.conditions.sampled import horizon_tick, linearise, loop_state, numbers
from pt_codegen.design.design import Design
from pt_codegen.ir.statements import StepProgram
from pt_codegen.lowering import position
from pt_codegen.model.plant import extended_matrices
from pt_codegen.model.schemes import get_scheme, position_filter

#: Relative resolution of the predicted boundaries.
RTOL = 1e-4
#: Where the predicted factor intervals are searched (as the scoreboard's scans).
FACTOR_RANGE = {"b0": (0.05, 20.0), "a0": (0.02, 50.0)}
#: The delays searched for the margin [samples].
DELAY_RANGE = 3.0


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


@dataclass(frozen=True)
class StepLinearization:
    """The generated step linearised in the steady phase: over X_c = (y, v, observer, other state)."""

    design: Design
    du: np.ndarray  # gradient of the command u
    rows: np.ndarray  # gradients of the next (observer, other state)
    names: tuple[str, ...]


def step_linearization(design: Design, prog: StepProgram) -> StepLinearization:
    """Forward-mode gradients of the lowered statement list at the origin, t past max(T1, T2)."""
    scheme = get_scheme(design.scheme)
    xh = [_sym(n) for n in scheme.STATE]
    extra = loop_state(design, prog)
    n = 2 + len(xh) + len(extra)
    eye = np.eye(n)
    point = numbers(prog, horizon_tick(design, prog))
    point.update({_sym(i.name): 0.0 for i in prog.inputs})
    point.update({x: 0.0 for x in xh})
    seeds = {_sym("y"): eye[0], _sym("v"): eye[1]}
    seeds.update({x: eye[2 + i] for i, x in enumerate(xh)})
    seeds.update({_sym(name): eye[2 + len(xh) + i] for i, name in enumerate(extra)})
    _, grad = linearise(prog, point, seeds, transform=lambda e: e.replace(sp.tanh, lambda a: a))
    du = grad.get(prog.outputs_map[prog.u_field], np.zeros(n))
    rows = np.array([grad.get(prog.next_state[s], np.zeros(n)) for s in [*scheme.STATE, *extra]])
    return StepLinearization(design, du, rows, ("x1", "x2", *scheme.STATE, *extra))


def plant_zoh(design: Design, b0_factor: float, a0_factor: float, phi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, G_old, G_new) of the true plant over one sample: x+ = Phi x + G_old u_old + G_new u_new,
    u_old held for phi*Ts, then u_new (exact, from matrix exponentials of (2))."""
    a0, a1, b0 = (design.param(k) for k in ("a0", "a1", "b0"))
    true = (a0 * a0_factor, a1, b0 * b0_factor)
    ts = design.Ts
    phi_all, g_all = _flow(true, ts)
    if phi == 0.0:
        return phi_all, np.zeros(2), g_all
    late_flow, g_new = _flow(true, (1.0 - phi) * ts)
    _, g_phi = _flow(true, phi * ts)
    return phi_all, late_flow @ g_phi, g_new


@functools.lru_cache(maxsize=1)
def _plant_function():
    """(A, B) of (2) over (x1, x2) as a numeric function of (a0, a1, b0), from extended_matrices."""
    a0, a1, b0 = sp.symbols("a0 a1 b0", real=True)
    Ae, Be = extended_matrices(a0, a1, b0)
    return sp.lambdify((a0, a1, b0), (Ae[:2, :2], Be[:2, 0]), modules="numpy")


@functools.lru_cache(maxsize=4096)
def _flow(true: tuple[float, float, float], t: float) -> tuple[np.ndarray, np.ndarray]:
    """exp(A t) and the integral of exp(A s) B over [0, t] (one matrix exponential)."""
    A, B = (np.array(m, dtype=float) for m in _plant_function()(*true))
    aug = np.zeros((3, 3))
    aug[:2, :2] = A
    aug[:2, 2] = B.ravel()
    E = scipy.linalg.expm(aug * t)
    return E[:2, :2], E[:2, 2]


def loop_matrix(lin: StepLinearization, b0_factor: float = 1.0, a0_factor: float = 1.0,
                tau: float | None = None) -> np.ndarray:
    """The closed loop's Jacobian over (x1, x2, step state, FIFO u_(k-1) .. u_(k-n-1)); ``tau``:
    the command applied that many samples late (default: the design's delay)."""
    tau = float(lin.design.delay if tau is None else tau)
    n_del = int(math.floor(tau + 1e-12))
    phi = max(0.0, tau - n_del)
    nc = lin.du.size
    nf = n_del + 1
    N = nc + nf
    J = np.zeros((N, N))
    Phi, g_old, g_new = plant_zoh(lin.design, b0_factor, a0_factor, phi)
    du = np.concatenate([lin.du, np.zeros(nf)])
    fifo = lambda j: np.eye(N)[nc + j - 1]  # noqa: E731 (u_(k-j), j = 1..nf)
    u_new = du if n_del == 0 else fifo(n_del)
    u_old = fifo(n_del + 1)
    J[:2, :2] = Phi
    J[:2] += np.outer(g_new, u_new) + np.outer(g_old, u_old)
    J[2:nc, :nc] = lin.rows
    J[nc] = du  # u_(k) becomes u_(k-1)
    for j in range(1, nf):
        J[nc + j] = fifo(j)
    return J


def radius(lin: StepLinearization, **kw) -> float:
    """Spectral radius of :func:`loop_matrix`."""
    return float(max(abs(np.linalg.eigvals(loop_matrix(lin, **kw)))))


def _crossing(f, start: float, end: float, points: int, geometric: bool) -> float:
    """The first x from ``start`` towards ``end`` where f(x) >= 1 (grid, then bisection to RTOL);
    inf (or -inf/0 going down) when none on the way."""
    grid = np.geomspace(start, end, points) if geometric else np.linspace(start, end, points)
    prev = grid[0]
    if f(prev) >= 1:
        return float(prev)
    for x in grid[1:]:
        if f(x) >= 1:
            good, bad = prev, x
            while abs(bad - good) > RTOL * max(abs(good), 1e-3):
                mid = math.sqrt(good * bad) if geometric else (good + bad) / 2
                good, bad = (mid, bad) if f(mid) < 1 else (good, mid)
            return float(bad)
        prev = x
    return math.inf if end > start else 0.0


def _radius_at(lin: StepLinearization, name: str, value: float) -> float:
    return radius(lin, **{name: value})


def factor_interval(lin: StepLinearization, key: str) -> tuple[float, float]:
    """The factors of the true ``key`` ("b0" or "a0"; the other at the model's), from 1 down and
    up, where rho first reaches 1 (0 or inf: none in :data:`FACTOR_RANGE`)."""
    lo, hi = FACTOR_RANGE[key]
    f = functools.partial(_radius_at, lin, f"{key}_factor")
    return _crossing(f, 1.0, lo, 40, True), _crossing(f, 1.0, hi, 40, True)


@dataclass(frozen=True)
class Margins:
    """Predicted boundaries: rho reaches 1 at these factors / delays (0 or inf: not in range)."""

    rho_nominal: float
    b0: tuple[float, float]
    a0: tuple[float, float]
    delay_early: float  # samples earlier than planned (a planned delay 0 has none: inf)
    delay_late: float  # samples later than planned


def margins(design: Design, prog: StepProgram, lin: StepLinearization | None = None) -> Margins:
    """The b0 and a0 intervals and the delay margin of the generated loop (see the module docstring)."""
    lin = lin or step_linearization(design, prog)
    out = {key: factor_interval(lin, key) for key in ("b0", "a0")}
    d0 = float(design.delay)
    late = _crossing(lambda t: radius(lin, tau=d0 + t), 0.0, DELAY_RANGE, 61, False)
    early = _crossing(lambda t: radius(lin, tau=d0 - t), 0.0, d0, 21, False) if d0 > 0 else math.inf
    return Margins(radius(lin), out["b0"], out["a0"], early, late)


def margin_rows(design: Design, prog: StepProgram, group: str, band: tuple[float, float]) -> list:
    """Rows of the conditions report: the predicted b0 and a0 intervals and the delay margin
    (information: they do not gate ``generate``)."""
    m = margins(design, prog)
    rho1 = sp.StrictLessThan(sp.Symbol("rho_true"), 1, evaluate=False)
    src = "linearised generated step (prog.body) + exact ZOH of the true plant, t >= max(T1, T2)"
    rows = []
    for key, (lo, hi) in (("b0", m.b0), ("a0", m.a0)):
        rows.append(Condition(
            f"sampled.generated.{key}_interval", group,
            f"true {key} / model {key} for which the generated loop neither alternates nor diverges (rho < 1)",
            src, "condition", rho1,
            (("rho reaches 1 below", "none in range" if lo == 0.0 else f"x{lo:.4g}"),
             ("rho reaches 1 above", "none in range" if math.isinf(hi) else f"x{hi:.4g}"),
             ("rho at the model", fmt(m.rho_nominal, 4))),
            status_of(lo < band[0] and hi > band[1]), gating=False,
            note=f"bisected to {RTOL:g} relative over x{FACTOR_RANGE[key][0]:g} .. x{FACTOR_RANGE[key][1]:g}; holds when "
                 f"the band [{band[0]:g}, {band[1]:g}] lies inside; the observed boundary: pt-codegen robustness"))
    late = "none within 3 samples" if math.isinf(m.delay_late) else f"{m.delay_late:.3f}"
    early = "none (planned 0)" if math.isinf(m.delay_early) else f"{m.delay_early:.3f}"
    rows.append(Condition(
        "sampled.generated.delay_margin", group,
        "the command applied one sample later than planned: the loop stays stable (delay margin > 1 sample)",
        src + "; fractional delay by the split ZOH", "condition",
        sp.StrictLessThan(1, sp.Symbol("tau_late"), evaluate=False),
        (("planned delay", str(design.delay)), ("late margin [samples]", late), ("early margin [samples]", early)),
        status_of(m.delay_late > 1.0), gating=False,
        note="rho reaches 1 when the command is applied this much later (earlier) than design.delay plans; a target "
             "that writes the command a sample late with code for delay 0 (or misreads delay 1) is past it: the "
             "command alternates or the loop runs away (docs/robustness.md)"))
    return rows + _filter_rows(design, group)


def _filter_rows(design: Design, group: str) -> list:
    """With design.noise_std > 0: the position filter's gain, noise gain and bias bound
    (:mod:`pt_codegen.lowering.position`), information."""
    if not position.enabled(design):
        return []
    K, q = position.gain(design)
    sigma = float(design.values["design.noise_std"])
    bound = q / K + position_filter.NOISE_SIGMAS * sigma * position_filter.noise_gain(K)
    return [Condition(
        "sampled.generated.position_filter", group,
        "the filtered position's error bound (remainder q/K + 3 sigma of the filtered noise) is below the stated sigma",
        "derived: Hermite increment of the measured velocity (plant (2)), gain minimising the bound", "condition",
        sp.StrictLessThan(sp.Symbol("bound"), sp.Symbol("sigma"), evaluate=False),
        (("design.noise_std [um]", f"{sigma:g}"), ("gain K", f"{K:.4g}"),
         ("noise gain sqrt(K/(2-K))", f"{position_filter.noise_gain(K):.3g}"), ("remainder q per sample [um]", f"{q:.3g}"),
         ("bound [um]", f"{bound:.3g}")),
        status_of(bound < sigma), gating=False,
        note="the filter reads the velocity as exact: a velocity sensor's own noise or scale error is not in the bound")]
