"""How accurately the emitted step computes the zoh observer's gain L(rho), against mpmath.

The step is rendered in process (:func:`pt_codegen.codegen.emit.render`) and its printed Python
reference, which the C matches bit for bit, is run for one sample at tick 0 with rho0 set so
that rho = rho0*Gamma1(0) takes each requested value; the gain the step computed is read from its
cache (``gain_L1..3``).  The reference is independent of the step's formulation: Phi = expm(A_e Ts)
and L = p(Phi) O^-1 e3 (Ackermann, p the monic polynomial with roots exp(r_i rho Ts)) at
:data:`DPS` digits, for the rho the step reports (so the rounding of rho itself is not counted).
"""
from __future__ import annotations

import types
from dataclasses import dataclass

import mpmath
import numpy as np

from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.codegen.emit import render
from pt_codegen.backends.python import import_reference
from pt_codegen.ir.statements import StepProgram
from pt_codegen.model.zoh import zoh_data

DPS = 50


@dataclass(frozen=True)
class GainError:
    rho: float  # the rho the step computed
    gains: tuple[float, float, float]  # L1..L3 as the step computed them
    exact: tuple[float, float, float]  # the 50-digit reference at that rho
    rel: tuple[float, float, float]  # |L_i - exact_i| / |exact_i|
    rel_map: tuple[float, float, float]  # |L_i - exact_i| / max(|exact_i|, |Phi_i1 - exact_i|)

    @property
    def worst(self) -> float:
        """The largest of ``rel_map``: each gain's error relative to the larger of the gain and of
        the error map's entry Phi_i1 - L_i it sets (L2 and Phi_11 - L1 each pass through 0 at some
        rho, where a relative error of that one number alone measures nothing but the crossing)."""
        return max(self.rel_map)


def exact_gain(design: Design, rho: float) -> tuple[float, float, float]:
    """L(rho) by Ackermann's formula on the exact ZOH model, in mpmath at :data:`DPS` digits."""
    with mpmath.workdps(DPS):
        a0, a1, b0 = (mpmath.mpf(design.param(k)) for k in ("a0", "a1", "b0"))
        T, r = mpmath.mpf(design.Ts), mpmath.mpf(rho)
        A = mpmath.matrix([[0, 1, 0], [-a0, -a1, 1], [0, 0, 0]])
        phi = mpmath.expm(A * T)
        poly = [mpmath.mpf(design.param(k)) for k in ("l1", "l2", "l3")]
        roots = mpmath.polyroots([1, *poly], maxsteps=500, extraprec=500)
        O = mpmath.matrix(3, 3)
        row = mpmath.matrix([[1, 0, 0]])
        for k in range(3):
            for j in range(3):
                O[k, j] = row[0, j]
            row = row * phi
        w = mpmath.lu_solve(O, mpmath.matrix([0, 0, 1]))
        p = mpmath.eye(3)
        for z in roots:
            p = p * (phi - mpmath.exp(z * r * T) * mpmath.eye(3))
        L = p * w
        return tuple(float(mpmath.re(L[i])) for i in range(3))


def load_reference(design: Design, prog: StepProgram | None = None) -> types.ModuleType:
    """The design's printed Python reference as a module (rendered in process from ``prog``, its
    step, built when not given; nothing read from disk)."""
    files = render(prog or build_step(design), design)
    return import_reference(files[f"{design.name}_ref.py"], f"<{design.name}_ref.py>",
                            f"_pt_codegen_zoh_accuracy_{design.name}_ref")


def step_gain(ref: types.ModuleType, design: Design, rho: float) -> tuple[float, tuple[float, float, float]]:
    """(rho, L) as the emitted step computes them at tick 0 with rho0 = rho*(T1 + mu1)."""
    p = ref.Params()
    p.rho0 = rho * (design.param("T1") + design.param("mu1"))
    st, inp, out = ref.State(), ref.Input(), ref.Output()
    if ref.init(st, p) != ref.OK:
        raise ValueError(f"rho = {rho}: rho0 = {p.rho0} is out of the design's range")
    status = ref.step(st, p, inp, out)
    if status != ref.OK:
        raise ValueError(f"rho = {rho}: the step returned status {status}")
    return out.rho, (st.gain_L1, st.gain_L2, st.gain_L3)


def _error(design: Design, rho: float, L) -> GainError:
    ex = exact_gain(design, rho)
    phi = zoh_data(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts, [1.0, 3.0, 3.0, 1.0]).phi
    rel = tuple(abs(a - b) / abs(b) for a, b in zip(L, ex))
    rel_map = tuple(abs(a - b) / max(abs(b), abs(phi[i][0] - b)) for i, (a, b) in enumerate(zip(L, ex)))
    return GainError(rho, tuple(L), ex, rel, rel_map)


def gain_errors(design: Design, rhos: list[float]) -> list[GainError]:
    """The emitted step's L(rho) against :func:`exact_gain` at each rho of ``rhos``."""
    ref = load_reference(design)
    return [_error(design, r, L) for r, L in (step_gain(ref, design, rho) for rho in rhos)]


def phi_basis_errors(design: Design, rhos: list[float]) -> list[GainError]:
    """The formulation the step used before (L = Ack0 + c1*Ack1 + c2*Ack2 + c3*Ack3, the Phi
    basis, c the coefficients of prod(z - z_i) from exp and cos), evaluated with numpy in the
    design's precision (constants rounded once, every operation rounded): what the expm1 and
    (Phi - I)^k basis of the step replaced, for comparison."""
    dt = np.float32 if design.precision == "single" else np.float64
    poly = [1.0, *(design.param(k) for k in ("l1", "l2", "l3"))]
    z = zoh_data(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts, poly)
    ack = np.array(z.ack, dtype=dt)
    out = []
    for rho in rhos:
        r = dt(rho)
        poles = [np.exp(dt(x) * r) for x in z.real_roots]
        c = np.array([1.0], dtype=dt)
        for p in poles:
            c = np.convolve(c, np.array([1.0, -p], dtype=dt)).astype(dt)
        for a, b in z.complex_roots:
            m = np.exp(dt(a) * r)
            c = np.convolve(c, np.array([1.0, dt(-2.0) * m * np.cos(dt(b) * r), m * m], dtype=dt)).astype(dt)
        L = ack[0] + c[1] * ack[1] + c[2] * ack[2] + c[3] * ack[3]
        out.append(_error(design, float(r), [float(x) for x in L]))
    return out
