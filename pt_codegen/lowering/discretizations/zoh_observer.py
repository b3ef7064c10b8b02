"""The exact ZOH discretization of the nominal extended model with the continuous design's
time-varying poles mapped to z = exp(lambda*Ts) (the matrices: :mod:`pt_codegen.model.zoh`); only for
schemes whose observer is linear in xh (``scheme.DISCRETIZATIONS``).  The gains L(rho) depend on
rho alone and are cached in the state."""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp
from sympy.codegen.cfunctions import expm1

from pt_codegen.design.design import Design
from pt_codegen.ir.statements import ConstArray, Constant, Field, LetBuilder
from pt_codegen.model.schemes.protocol import has_hook, option
from pt_codegen.model.zoh import shifted_coefficients, zoh_data
from pt_codegen.model.zoh_ramp import ramp_direction
from pt_codegen.lowering.discretizations.base import Discretization, StepContext, sym

#: The zoh observer's gain cache: L(rho) depends on rho alone, so the gains of the last sample are
#: reused while rho is unchanged (every sample once t >= T1, whatever the parameters).
GAIN_CACHE = (
    Field("gain_rho", unit="1/s", doc="rho the cached gains belong to (0: none yet; rho > 0 always)"),
    Field("gain_L1", unit="-", doc="cached observer gain L1(gain_rho)"),
    Field("gain_L2", unit="1/s", doc="cached observer gain L2(gain_rho)"),
    Field("gain_L3", unit="1/s^2", doc="cached observer gain L3(gain_rho)"),
)
GAIN_NAMES = ("L1", "L2", "L3")


def const_maker(consts: list[Constant]):
    """``const(name, value, comment[, array, index])``: a named constant appended to ``consts``
    (0 and 1 folded), printed as entry ``index`` of ``array`` when one is given."""
    def const(name: str, value: float, comment: str, array: ConstArray | None = None, index: tuple = ()) -> sp.Expr:
        if value in (0.0, 1.0):  # exact: fold, so no multiplication by 0 or 1 is printed
            return sp.Integer(int(value))
        s = sym(name)
        consts.append(Constant(s, value, comment, array, index))
        return s
    return const


def matrix(name: str, rows, comment: str) -> ConstArray:
    """The whole matrix (or vector) ``rows`` as one printed array."""
    values = tuple(tuple(float(x) for x in r) if hasattr(r, "__len__") else float(r) for r in rows)
    return ConstArray(name, values, comment)


def zoh_model(design: Design, scheme, P, method: str = "zoh"):
    """(phi, bd, constants, data): the exact ZOH of the nominal model (2) over (x1, x2, d) at Ts
    as named constants (Phi_ij, Bd_i), shared by the zoh observer and the implicit law
    (``method`` zoh: the observer's gain is placed from ``data``, which needs a Hurwitz
    polynomial; the implicit law alone uses Phi and Bd only)."""
    # a scheme without a linear observer (FTESO) needs Phi and Bd only: any Hurwitz polynomial
    # fills the unused root data
    poly = ([float(c.xreplace({s: design.param(k) for k, s in vars(P).items()})) for c in scheme.observer_polynomial(P)]
            if has_hook(scheme, "observer_polynomial") else [1.0, 6.0, 11.0, 6.0])
    data = zoh_data(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts, poly,
                    require_hurwitz=method == "zoh")
    consts: list[Constant] = []
    const = const_maker(consts)
    Phi = matrix("Phi", data.phi, "Phi = expm(A_e*Ts), ZOH of (2) over (x1, x2, d)")
    Bd = matrix("Bd", data.bd, "Bd = int_0^Ts expm(A_e*tau) d tau * B_e")
    phi = [[const(f"Phi_{i + 1}{j + 1}", data.phi[i][j], Phi.comment, Phi, (i, j)) for j in range(3)] for i in range(3)]
    bd = [const(f"Bd_{i + 1}", data.bd[i], Bd.comment, Bd, (i,)) for i in range(3)]
    return phi, bd, consts, data


def _model(phi, bd, xh, u) -> list[sp.Expr]:
    """Phi*xh + Bd*u."""
    return [sum(phi[i][j] * xh[j] for j in range(3)) + bd[i] * u for i in range(3)]


class ZOH(Discretization):
    """The ZOH observer: gains first (before the controller), cached while rho is unchanged."""

    name = "zoh"
    state = GAIN_CACHE
    cache_fields = tuple(f.name for f in GAIN_CACHE)

    def before_controller(self, ctx: StepContext) -> None:
        # The gains need only t: computed first, so the calls to exp and cos come before the
        # controller's values exist (fewer values to keep across the calls).
        scheme, lb = ctx.scheme, ctx.lb
        self.gain = scheme.observer_gain(lb, ctx.P, ctx.t)
        self.rho = scheme.zoh_gain_scale(self.gain) if has_hook(scheme, "zoh_gain_scale") else self.gain  # what multiplies the roots
        phi, bd, consts, data = ctx.model
        consts = list(consts)
        const = const_maker(consts)
        NAck = matrix("NAck", data.nack, "Ackermann in N = Phi - I: L = NAck[0] + d1*NAck[1] + d2*NAck[2] + d3*NAck[3], "
                      "NAck[k] = N^(3-k) O^-1 e3")
        self.nack = [[const(f"NAck{k}_{i + 1}", data.nack[k][i], NAck.comment, NAck, (k, i)) for i in range(3)]
                     for k in range(4)]
        self.gains = lb.branch(sp.Eq(self.rho, sym("gain_rho")), self._cached, lambda arm: self._fresh(arm, const, data),
                               list(GAIN_NAMES), "L depends on rho alone: reuse the cached gains while rho is unchanged")
        nonlinear = has_hook(scheme, "zoh_update")
        # the Phi-basis vectors: a nonlinear phase's correction uses Ack1 = Phi^2 O^-1 e3 (the deadbeat gain)
        Ack = matrix("Ack", data.ack, "Ack[k] = Phi^(3-k) O^-1 e3 (Ackermann's vectors)") if nonlinear else None
        self.ack = [[const(f"Ack{k}_{i + 1}", data.ack[k][i], Ack.comment, Ack, (k, i)) for i in range(3)]
                    for k in range(4)] if nonlinear else None
        Gam = matrix("Gam", data.gam, "Gamma = int_0^Ts expm(A_e*tau) d tau (a correction held over Ts)") if nonlinear else None
        self.gam = [[const(f"Gam_{i + 1}{j + 1}", data.gam[i][j], Gam.comment, Gam, (i, j))
                     for j in range(3)] for i in range(3)] if nonlinear else None
        ctx.constants += consts

    def _fresh(self, arm: LetBuilder, const, data) -> None:
        rr = [const(f"root_r{i + 1}", r, "real root of s^3 + l1 s^2 + l2 s + l3, times Ts") for i, r in enumerate(data.real_roots)]
        cc = [(const(f"root_a{i + 1}", a, "real part of a complex root pair, times Ts"),
               const(f"root_h{i + 1}", b / 2, "half the imaginary part of a complex root pair, times Ts"))
              for i, (a, b) in enumerate(data.complex_roots)]
        gain_statements(arm, self.rho, self.nack, rr, cc, list(GAIN_NAMES))

    @staticmethod
    def _cached(arm: LetBuilder) -> None:
        for n in GAIN_NAMES:
            arm.let(n, sym(f"gain_{n}"), "the last sample's gain: rho is unchanged")

    def _linear(self, ctx: StepContext, arm: LetBuilder, xh, y, u) -> list[sp.Symbol]:
        phi, bd = ctx.model[0], ctx.model[1]
        xt1 = arm.let("xt1", y - xh[0], "innovation y - xh1")
        return [arm.let(f"{n}_next", sum(phi[i][j] * xh[j] for j in range(3)) + bd[i] * u + self.gains[i] * xt1,
                        "ZOH observer: Phi*xh + Bd*u + L*(y - xh1)")
                for i, n in enumerate(ctx.scheme.STATE)]

    def update(self, ctx: StepContext, u: sp.Expr) -> list[sp.Symbol]:
        """Phi*xh + Bd*u + L*(y - xh1); a scheme with ``zoh_update`` (a nonlinear phase) lets its
        own update from the linear one and Phi, Bd, Gamma."""
        if self.gam is None:
            return self._linear(ctx, ctx.lb, ctx.xh, ctx.y, u)
        phi, bd = ctx.model[0], ctx.model[1]
        z = SimpleNamespace(phi=phi, bd=bd, gam=self.gam, ack=self.ack,
                            linear=lambda arm, xh, y, uu: self._linear(ctx, arm, xh, y, uu))
        return ctx.scheme.zoh_update(ctx.lb, ctx.P, self.gain, ctx.xh, ctx.y, u, z)

    def dhat_rate(self, ctx: StepContext) -> sp.Expr:
        """d_hat' of this observer over the coming sample: (dhat_next - dhat)/Ts of the update
        Phi*xh + Bd*u + L*(y - xh1), d's row (its Bd entry is 0: the command does not enter it)."""
        phi, bd = ctx.model[0], ctx.model[1]
        if bd[2] != 0:
            raise ValueError("the zoh observer's d row depends on the command: no d_hat' before the control law")
        row = sum(phi[2][j] * ctx.xh[j] for j in range(3)) + self.gains[2] * (ctx.y - ctx.xh[0])
        return (row - ctx.xh[2]) / ctx.Ts

    def ramp_estimate(self, ctx: StepContext, gain: sp.Expr = sp.Integer(1)) -> list[sp.Symbol]:
        """(x2, d) of the estimate corrected along the observer's steady ramp error
        (:mod:`pt_codegen.model.zoh_ramp`): xh + m*i, m from the gains of this sample, i the
        innovation y - xh1, or with ``gain`` < 1 (design.ramp_gain) its first-order low-pass
        i_k = i_(k-1) + gain*(y - xh1 - i_(k-1)), which passes a steady innovation (the ramp's)
        unchanged and white noise with the gain sqrt(gain/(2 - gain))."""
        phi, data, lb = ctx.model[0], ctx.model[3], ctx.lb
        const = const_maker(ctx.constants)
        w = [const(f"w_ramp{i + 1}", data.gam[i][2], "w = (int_0^Ts expm(A_e*tau) d tau) e3: a ramp of d over the sample")
             for i in range(3)]
        m = ramp_direction(phi, self.gains, w)
        innov = lb.let("innov", ctx.y - ctx.xh[0], "innovation y - xh1 at t_k (design.estimate = ramp)")
        if gain != 1:
            prev = sym(RAMP_STATE[0].name)
            innov = lb.let("innov_f_next", prev + gain * (innov - prev),
                           "the innovation low-passed (design.ramp_gain): a steady innovation passes unchanged")
            ctx.ramp_next = {RAMP_STATE[0].name: innov}
        return [lb.let(f"{n}_ramp", ctx.xh[i] + m[i] * innov,
                       "estimate corrected along the observer's steady error under a ramp of d (design.estimate)")
                for i, n in ((1, "xh2"), (2, "dhat"))]

    def prediction(self, ctx: StepContext) -> list[sp.Expr]:
        """Phi*xh + Bd*u_prev: no measurement, so no gain."""
        return _model(ctx.model[0], ctx.model[1], ctx.xh, ctx.u_prev)

    def next_state(self, ctx: StepContext) -> dict[str, sp.Expr]:
        out: dict[str, sp.Expr] = {"gain_rho": self.rho}
        out.update({f"gain_{n}": sym(n) for n in GAIN_NAMES})
        return out

    def state_init(self) -> dict[str, sp.Expr]:
        return {f.name: sp.Integer(0) for f in GAIN_CACHE}

    def notes(self, ctx: StepContext) -> list[str]:
        return [option(ctx.scheme, "ZOH_NOTE"),
                "The observer gains L(rho) are cached in the state (gain_*): recomputed only when rho changes (t < T1, or a retuned rho0 or mu1)."]


#: The state of the ramp estimate's innovation filter (design.ramp_gain < 1).
RAMP_STATE = [Field("innov_f", unit="um", doc="the low-passed innovation of the last sample (design.ramp_gain)")]


def gain_statements(arm: LetBuilder, rho, nack, rr, cc, names: list[str]) -> None:
    """Lets L(rho) by Ackermann's formula in N = Phi - I (``nack``: N^(3-k) O^-1 e3) from the
    desired polynomial in q = z - 1, built from expm1 and sin(theta/2) of the roots times Ts
    (``rr`` real, ``cc`` (alpha, beta/2) pairs): every coefficient a sum of positive products
    (:func:`pt_codegen.model.zoh.shifted_coefficients`), so no gain is formed by cancellation."""
    real = [arm.let(f"zq{i + 1}", -expm1(r * rho), "1 - z_i = -expm1(r_i*Ts*rho) > 0 for a real pole z_i")
            for i, r in enumerate(rr)]
    pairs = []
    for i, (a, h) in enumerate(cc):
        em = arm.let(f"zem{i + 1}", expm1(a * rho), "m - 1 = expm1(alpha_i*Ts*rho) of a complex pole pair m*exp(+-i theta)")
        sh = arm.let(f"zsh{i + 1}", sp.sin(h * rho), "sin(theta/2), theta = beta_i*Ts*rho")
        g = arm.let(f"zg{i + 1}", 4 * (1 + em) * sh * sh, "4*m*sin(theta/2)^2 = 2*m*(1 - cos(theta))")
        pairs.append((arm.let(f"zb{i + 1}", g - 2 * em, "q coefficient of the pair: 2*(1 - m*cos(theta)) > 0"),
                      arm.let(f"zc{i + 1}", em * em + g, "constant of the pair: |m*exp(i theta) - 1|^2 > 0")))
    d = [arm.let(f"dpoly{i + 1}", di, "desired discrete polynomial in q = z - 1, coefficient")
         for i, di in enumerate(shifted_coefficients(real, pairs))]
    for i, n in enumerate(names):
        arm.let(n, nack[0][i] + d[0] * nack[1][i] + d[1] * nack[2][i] + d[2] * nack[3][i],
                "observer gain by Ackermann's formula in N = Phi - I")
