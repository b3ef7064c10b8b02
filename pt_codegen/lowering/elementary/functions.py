"""The elementary functions the generated step calls, each defined once as an op list.

``build(name, precision, x, prefix)`` returns the statements computing ``name(x)`` in the format
from ``+ - * /``, comparisons and selects only (:mod:`.ops`):

* **exp**: k = round(x/ln 2) by the add-magic-constant trick, r = x - k*ln2_hi - k*ln2_lo
  (Cody-Waite: ln2_hi has trailing zeros, so k*ln2_hi and the first subtraction are exact),
  exp(r) by the kernel of :mod:`.fit`, then 2^k as a product of exact powers of two selected by
  comparisons (k's binary digits), applied as (p*s_a)*s_b so that only the last product rounds
  (also into the subnormal range); x above the overflow threshold gives +inf, below the underflow
  threshold +0, NaN gives NaN.
* **expm1**: exp's reduction and kernel; where k = 0 (|x| <= ln2/2, r = x exactly) the kernel's
  r + r^2*g(r) itself, with no 1 added and subtracted, so small arguments keep their relative
  accuracy; 2*(exp(r) - 1) + 1 for k = 1, (exp(r) - 1)/2 - 1/2 for k = -1, exp(x) - 1 beyond
  (no cancellation there); +inf, -1 and NaN as exp gives +inf, +0 and NaN.
* **cos**, **sin**: n = round(x*2/pi) (magic trick), r = x - n*(c1 + c2 + c3 + c4) with four
  pieces of pi/2 (the first three short enough that n*ci is exact for |n| <= 2^B), the quadrant
  n mod 4 from floor(n/4) (magic trick again, all exact), then the cos or sin kernel with its
  sign.  Domain |x| <= REDUCTION_LIMIT; beyond it (and for +-inf, NaN) the result is NaN.
* **tanh**: the odd kernel for |x| < TANH_SMALL; 1 - 2/(exp(2|x|) + 1) with its sign up to the
  point where tanh rounds to +-1; +-1 beyond; NaN gives NaN.

Generation-time numbers (thresholds, split constants) come from mpmath and are rounded once to
the format; the kernel coefficients from :mod:`.coefficients`.
"""
from __future__ import annotations

import math

import mpmath as mp
import numpy as np

from pt_codegen.lowering.elementary.coefficients import COEFFICIENTS
from pt_codegen.lowering.elementary.fit import TANH_SMALL
from pt_codegen.lowering.elementary.formats import FORMATS, Format
from pt_codegen.lowering.elementary.names import NAMES
from pt_codegen.lowering.elementary.ops import Op, Seq, check_constants, prune

#: Bits of n (quadrant count) for which n*c1, n*c2, n*c3 are exact.
REDUCTION_BITS = {"single": 12, "double": 20}


def _split(value: mp.mpf, fmt: Format, pieces: int, bits: int) -> list[float]:
    """``value`` as ``pieces`` numbers: all but the last with p - bits significant bits."""
    out = []
    rest = mp.mpf(value)
    for i in range(pieces):
        if i < pieces - 1:
            e = int(mp.floor(mp.log(abs(rest), 2)))
            q = mp.mpf(2) ** (e - (fmt.p - bits) + 1)
            piece = float(mp.nint(rest / q) * q)
        else:
            piece = fmt.round(float(rest))
        out.append(piece)
        rest = rest - mp.mpf(piece)
    return out


def reduction_limit(precision: str) -> float:
    """|x| beyond which cos and sin return NaN: (2^B - 1)*pi/2, rounded down to the format."""
    fmt = FORMATS[precision]
    with mp.workdps(50):
        return fmt.round(float(mp.mpf(2 ** REDUCTION_BITS[precision] - 1) * mp.pi / 2 * (1 - mp.mpf(2) ** -30)))


def _toward(fmt: Format, v: float, direction: float) -> float:
    """The neighbour of ``v`` in the format, toward ``direction``."""
    if fmt.p == 53:
        return math.nextafter(v, direction)
    return float(np.nextafter(np.float32(v), np.float32(direction)))


def _exp_thresholds(fmt: Format) -> tuple[float, float]:
    """(x above which exp(x) overflows, x below which exp(x) rounds to 0), in the format."""
    with mp.workdps(50):
        over = mp.log(mp.mpf(fmt.max) * (1 + mp.mpf(2) ** -fmt.p))  # rounds to inf beyond
        under = mp.log(mp.mpf(fmt.denorm_min) / 2)  # exp(x) <= half the smallest subnormal
        hi = fmt.round(float(over))
        if hi > over:
            hi = _toward(fmt, hi, 0.0)
        lo = fmt.round(float(under))
        if lo > under:
            lo = _toward(fmt, lo, -math.inf)
    return hi, lo


def _inf(s: Seq, fmt: Format) -> str:
    """+inf as the overflowing product 2^emax * 2^emax (no non-finite literal is printed)."""
    big = 2.0 ** fmt.emax
    return s.mul(big, big, "+inf")


def _exp(s: Seq, x: str, fmt: Format, domain: tuple[float, float] | None = None) -> str:
    """Statements of exp(x) (see the module docstring); returns the result's name.

    ``domain`` (lo, hi): the only arguments whose result is used (tanh's exp(2|x|)).  The
    statements that are the identity there are left out (the overflow and underflow selects,
    the scale s_a = 1, the sign of k, the binary digits of 2^k above the largest k): over the
    domain the result is the same bit for bit, elsewhere it is not defined."""
    return _exp_core(s, x, fmt, domain)[2]


def _expm1(s: Seq, x: str, fmt: Format) -> str:
    """Statements of expm1(x) = exp(x) - 1 without its cancellation near 0 (module docstring)."""
    kf, em, res = _exp_core(s, x, fmt)
    near = s.select(s.cmp("eq", kf, 1.0), s.add(s.mul(em, 2.0), 1.0, "2*(exp(r) - 1) + 1, k = 1"),
                    s.select(s.cmp("eq", kf, -1.0), s.sub(s.mul(em, 0.5), 0.5, "(exp(r) - 1)/2 - 1/2, k = -1"),
                             s.sub(res, 1.0, "exp(x) - 1, |k| >= 2: no cancellation")))
    return s.select(s.cmp("eq", kf, 0.0), em, near, "expm1(x): r + r^2*g(r) itself where k = 0 (r = x)")


def _exp_core(s: Seq, x: str, fmt: Format, domain: tuple[float, float] | None = None) -> tuple[str, str, str]:
    """(k, exp(r) - 1 = r + r^2*g(r), exp(x)): the statements exp and expm1 share (``domain``:
    see :func:`_exp`)."""
    c = COEFFICIENTS[fmt.name]["exp"]
    over, under = _exp_thresholds(fmt)
    with mp.workdps(50):
        inv_ln2 = fmt.round(float(1 / mp.log(2)))
        ln2_hi, ln2_lo = _split(mp.log(2), fmt, 2, 11)
    t = s.mul(x, inv_ln2, "x/ln2")
    kf = s.round_integer(t, fmt.magic, "k = round(x/ln2)")
    r = s.sub(s.sub(x, s.mul(kf, ln2_hi), "exact (Cody-Waite)"), s.mul(kf, ln2_lo), "r = x - k*ln2, |r| <= ln2/2")
    q = s.horner([float.fromhex(h) for h in c], r, "exp kernel g(r)")
    em = s.add(r, s.mul(s.mul(r, r), q), "exp(r) - 1 = r + r^2*g(r)")
    p = s.add(1.0, em, "exp(r) = 1 + (r + r^2*g(r))")
    low = 2 ** int(math.log2(fmt.emax))
    k_lo, k_hi = (-math.inf, math.inf) if domain is None else (math.floor(domain[0] / math.log(2)) - 1,
                                                                 math.ceil(domain[1] / math.log(2)) + 1)
    if -low <= k_lo and k_hi <= fmt.emax:  # s_a = 1: 2^k is normal
        sa, k1 = 1.0, kf
    else:  # 2^k = s_a*s_b: s_a = 2 (k > emax) or 2^-LOW (k < -LOW) so that s_b = 2^k' is normal.
        big = s.cmp("gt", kf, float(fmt.emax))
        small = s.cmp("lt", kf, float(-low))
        sa = s.select(big, 2.0, s.select(small, 2.0 ** -low, 1.0), "s_a")
        k1 = s.select(big, s.sub(kf, 1.0), s.select(small, s.add(kf, float(low)), kf), "k' = k - log2(s_a)")
    sb = _power_of_two(s, k1, low if k_hi > low else 2 ** int(math.log2(max(k_hi, 1))), k_lo >= 0)
    res = s.mul(p, sb, "exp(r)*2^k") if sa == 1.0 else s.mul(s.mul(p, sa), sb, "exp(r)*2^k: only this product rounds")
    if domain is not None and under < domain[0] and domain[1] < over:
        return kf, em, res
    res = s.select(s.cmp("lt", x, under), 0.0, res, "underflow to +0")
    return kf, em, s.select(s.cmp("gt", x, over), _inf(s, fmt), res, "overflow to +inf")


def _power_of_two(s: Seq, k1: str, top: int, nonnegative: bool) -> str | float:
    """2^k1 for an integer |k1| < 2*top as a product of exact powers of two selected by k1's
    binary digits (``nonnegative``: k1 >= 0 is known, no sign test)."""
    if nonnegative:
        neg, kk = None, k1
    else:
        neg = s.cmp("lt", k1, 0.0, "k' < 0")
        kk = s.abs(k1, "|k'|")
    sb: str | float = 1.0
    bit = top
    while bit >= 1:
        has = s.cmp("ge", kk, float(bit), f"binary digit {bit} of |k'|")
        factor = 2.0 ** bit if neg is None else s.select(neg, 2.0 ** -bit, 2.0 ** bit)
        sb = s.select(has, s.mul(sb, factor), sb, "exact power of two")
        kk = s.select(has, s.sub(kk, float(bit)), kk)
        bit //= 2
    return sb


def _trig(s: Seq, x: str, fmt: Format, want: str) -> str:
    cc = [float.fromhex(h) for h in COEFFICIENTS[fmt.name]["cos"]]
    sc = [float.fromhex(h) for h in COEFFICIENTS[fmt.name]["sin"]]
    bits = REDUCTION_BITS[fmt.name]
    with mp.workdps(60):
        two_over_pi = fmt.round(float(2 / mp.pi))
        pio2 = _split(mp.pi / 2, fmt, 4, bits)
    n = s.round_integer(s.mul(x, two_over_pi, "x*2/pi"), fmt.magic, "n = round(x*2/pi)")
    r: str = x
    for i, piece in enumerate(pio2):
        r = s.sub(r, s.mul(n, piece), f"r = x - n*pi/2, piece {i + 1} of pi/2")
    f = s.mul(n, 0.25)
    g = s.round_integer(f, fmt.magic)
    g = s.select(s.cmp("gt", g, f), s.sub(g, 1.0), g, "floor(n/4)")
    quad = s.sub(n, s.mul(g, 4.0), "n mod 4")
    z = s.mul(r, r)
    cos_r = s.add(s.sub(1.0, s.mul(z, 0.5)), s.mul(s.mul(z, z), s.horner(cc, z, "cos kernel")), "cos(r)")
    sin_r = s.add(r, s.mul(r, s.mul(z, s.horner(sc, z, "sin kernel"))), "sin(r)")
    # cos(x) = cos r, -sin r, -cos r, sin r; sin(x) = sin r, cos r, -sin r, -cos r (quadrant 0..3).
    a, b = (cos_r, sin_r) if want == "cos" else (sin_r, cos_r)
    na, nb = s.neg(a), s.neg(b)
    if want == "cos":
        table = (a, nb, na, b)
    else:
        table = (a, b, na, nb)
    res = s.select(s.cmp("lt", quad, 2.5), s.select(s.cmp("lt", quad, 1.5), s.select(s.cmp("lt", quad, 0.5), table[0], table[1]), table[2]), table[3])
    ax = s.abs(x, "|x|")
    inf = _inf(s, fmt)
    nan = s.sub(inf, inf, "NaN")
    return s.select(s.cmp("le", ax, reduction_limit(fmt.name)), res, nan, f"{want}(x); NaN beyond the reduction's domain")


def _tanh(s: Seq, x: str, fmt: Format) -> str:
    c = [float.fromhex(h) for h in COEFFICIENTS[fmt.name]["tanh"]]
    with mp.workdps(50):
        one_at = fmt.round(float(mp.log(mp.mpf(2) ** (fmt.p + 3)) / 2))  # 1 - tanh < ulp(1)/4 beyond
    neg = s.cmp("lt", x, 0.0)
    ax = s.abs(x, "|x|")
    z = s.mul(x, x)
    small = s.add(x, s.mul(x, s.mul(z, s.horner(c, z, "tanh kernel"))), "tanh(x) = x + x*z*g(z)")
    e = _exp(s, s.mul(ax, 2.0), fmt, (2.0 * TANH_SMALL, 2.0 * one_at))  # used only for |x| in [TANH_SMALL, one_at]
    m = s.sub(1.0, s.div(2.0, s.add(e, 1.0)), "tanh(|x|) = 1 - 2/(exp(2|x|) + 1)")
    mid = s.select(neg, s.neg(m), m)
    sign = s.select(neg, -1.0, 1.0)
    tail = s.select(s.cmp("gt", ax, one_at), sign, ax, "+-1 where tanh rounds to it; NaN stays NaN")
    return s.select(s.cmp("lt", ax, TANH_SMALL), small, s.select(s.cmp("le", ax, one_at), mid, tail), "tanh(x)")


def build(name: str, precision: str, x: str = "x", prefix: str = "e") -> tuple[list[Op], str]:
    """(statements, result name) of ``name(x)`` in ``precision`` ("single" or "double")."""
    fmt = FORMATS[precision]
    s = Seq(prefix)
    if name == "exp":
        res = _exp(s, x, fmt)
    elif name == "expm1":
        res = _expm1(s, x, fmt)
    elif name in ("cos", "sin"):
        res = _trig(s, x, fmt, name)
    elif name == "tanh":
        res = _tanh(s, x, fmt)
    else:
        raise ValueError(f"no generated {name!r}: one of {', '.join(NAMES)}")
    ops = prune(s.ops, res)
    check_constants(ops, fmt)
    return ops, res
