"""The deployed discrete observer over the transient [0, T1): the product of its real error maps.

The continuous observer's rows (:mod:`.eso_error`) show that its error contracts; this module
shows the same for the sampled observer the generated code runs.  At each sample k with
t_k < T1 the step's error map J_k = d xh_{k+1} / d xh_k (the command held: the observer and the
plant see the same u) is measured on the printed Python reference of the design's own step (bit
for bit the C, so its constants Phi, Bd, its gain L(rho_k) and its update statements are the
generated code's): one step from xh = 0 and one from each xh = h_j e_j, the command's part
Bd*u (the step's own Bd and output u) taken out.  The product P = J_{K-1} ... J_0 maps the
estimation error at t = 0 to the one at T1 (plant on its nominal model, d constant).

Shown in the sample-time units of :func:`pt_codegen.model.zoh.zoh_data` (x2*Ts, d*Ts^2: D = diag(1,
Ts, Ts^2)), where the three errors are comparable: ||D P D^-1||_2 < 1 says every initial error
has shrunk by T1.  For comparison, the continuous observer's transition matrix over [0, T1) of
its error dynamics, derived from the scheme's ``observer_rhs`` and the plant (2), integrated by
scipy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Callable

import numpy as np
import scipy.integrate
import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step, exact_rate
from pt_codegen.ir.statements import StepProgram
from pt_codegen.model.plant import plant_rhs
from pt_codegen.model.schemes import get_scheme
from pt_codegen.analysis.zoh_accuracy import load_reference
from pt_codegen.analysis.conditions.model import UNCHECKED, Condition, Norm, fmt, status_of


def _lt(a, b) -> sp.Relational:
    return sp.StrictLessThan(a, b, evaluate=False)


@dataclass(frozen=True)
class TransientProduct:
    samples: int  # K: the samples with t_k < T1
    product: np.ndarray  # D P D^-1
    norm: float  # ||D P D^-1||_2
    spectral_radius: float
    peak: float  # max over k of ||D J_k ... J_0 D^-1||_2: the largest transient growth
    continuous_norm: float  # the same norm of the continuous observer's transition matrix
    continuous_spectral_radius: float


def transient_samples(design: Design) -> int:
    """K = the number of samples k with t_k = k*Ts < T1."""
    T1, Ts = design.param("T1"), design.Ts
    rate = exact_rate(Ts)
    return int(math.ceil(T1 * rate - 1e-9)) if rate is not None else int(math.ceil(T1 / Ts - 1e-9))


def _step_map(ref: ModuleType, design: Design, k: int, scale: np.ndarray) -> np.ndarray:
    """J_k in the scaled units: columns from one-sided differences of the (affine) update."""
    scheme = get_scheme(design.scheme)
    names = list(scheme.STATE)
    bd = np.array(ref.Bd, dtype=float)  # the step's own Bd array

    def update(xh: np.ndarray) -> np.ndarray:
        st, p, inp, out = ref.State(), ref.Params(), ref.Input(), ref.Output()
        for n, x in zip(names, xh):
            setattr(st, n, float(x))
        st.tick = k
        status = ref.step(st, p, inp, out)
        if status != ref.OK:
            raise ValueError(f"sample {k}: the step returned status {status}")
        nxt = np.array([getattr(st, n) for n in names])
        return nxt if design.delay else nxt - bd * out.u  # with a delay the observer uses u_prev = 0

    base = update(np.zeros(3))
    cols = [(update(np.eye(3)[j] / scale[j]) - base) * scale for j in range(3)]
    return np.array(cols).T


def _continuous_transition(design: Design) -> np.ndarray:
    """D Phi_c(T1, 0) D^-1 of the continuous observer's error e = x - xh (u cancels, d constant)."""
    scheme = get_scheme(design.scheme)
    P = scheme.symbols()
    e = sp.symbols("e1:4", real=True)
    xh = sp.symbols("xh1:4", real=True)
    rho, u = sp.Symbol("rho", positive=True), sp.Symbol("u", real=True)
    x = [a + b for a, b in zip(xh, e)]
    v = x[1] if design.velocity == "measured" else xh[1]
    fp = list(plant_rhs(x[0], x[1], u, x[2], P.a0, P.a1, P.b0)) + [sp.Integer(0)]
    fo = scheme.observer_rhs(P, list(xh), x[0], v, u, rho)
    vals = {getattr(P, k): design.param(k) for k in vars(P)}
    M = sp.Matrix([[sp.diff(a - b, ej) for ej in e] for a, b in zip(fp, fo)]).xreplace(vals)
    if any(s in M.free_symbols for s in (*xh, u)):
        raise ValueError("the continuous observer error dynamics are not linear in the error")
    Mf = sp.lambdify(rho, M, "numpy")
    rho0, T1, mu1, Ts = design.param("rho0"), design.param("T1"), design.param("mu1"), design.Ts
    D = np.diag([1.0, Ts, Ts**2])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        A = D @ np.array(Mf(rho0 / (T1 + mu1 - t)), dtype=float) @ np.linalg.inv(D)
        return (A @ y.reshape(3, 3)).ravel()

    sol = scipy.integrate.solve_ivp(rhs, (0.0, T1), np.eye(3).ravel(), method="Radau", rtol=1e-10, atol=1e-14)
    return sol.y[:, -1].reshape(3, 3)


def transient_product(design: Design, prog: StepProgram | None = None,
                      mutate: Callable[[ModuleType], None] | None = None) -> TransientProduct:
    """The product of the deployed observer's error maps over [0, T1) (module docstring);
    ``mutate`` may change the loaded reference first (a planted defect, for the tests)."""
    ref = load_reference(design, prog or build_step(design))
    if mutate is not None:
        mutate(ref)
    Ts = design.Ts
    scale = np.array([1.0, Ts, Ts**2])
    K = transient_samples(design)
    prod, peak = np.eye(3), 0.0
    for k in range(K):
        prod = _step_map(ref, design, k, scale) @ prod
        peak = max(peak, float(np.linalg.norm(prod, 2)))
    cont = _continuous_transition(design)
    return TransientProduct(K, prod, float(np.linalg.norm(prod, 2)), float(max(abs(np.linalg.eigvals(prod)))), peak,
                            float(np.linalg.norm(cont, 2)), float(max(abs(np.linalg.eigvals(cont)))))


def transient_row(design: Design, prog: StepProgram | Exception, group: str) -> Condition:
    """The report's row: ||D P D^-1||_2 < 1 for the design's own discretization (gating for zoh)."""
    method = design.discretization
    key, title = f"sampled.observer_transient.{method}", f"deployed observer ({method}): error maps over [0, T1)"
    P = sp.MatrixSymbol("P", 3, 3)
    form = _lt(Norm(sp.MatrixSymbol("D", 3, 3) * P * sp.MatrixSymbol("D^-1", 3, 3)), 1)
    if isinstance(prog, Exception):
        return Condition(key, group, title, "generated step", "condition", form, (), UNCHECKED, gating=method == "zoh",
                         note=f"no step: {prog}")
    r = transient_product(design, prog)
    return Condition(
        key, group, title, "printed reference of the generated step (bit for bit the C)", "condition", form,
        (("samples K", str(r.samples)), ("||D P D^-1||", fmt(r.norm)), ("spectral radius of P", fmt(r.spectral_radius)),
         ("peak ||D J_k...J_0 D^-1||", fmt(r.peak, 3)), ("continuous observer: norm", fmt(r.continuous_norm)),
         ("continuous: spectral radius", fmt(r.continuous_spectral_radius))),
        status_of(r.norm < 1), gating=method == "zoh",
        note=("P = J_{K-1}...J_0, J_k = d xh_{k+1}/d xh_k of the step at t_k < T1 (its Phi, Bd, L(rho_k)), u held; "
              "D = diag(1, Ts, Ts^2): every initial estimation error has shrunk by T1 when the norm is below 1. "
              "The continuous observer's transition matrix over [0, T1) for comparison"),
    )
