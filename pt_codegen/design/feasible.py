"""Numerical feasibility of a design: what the discretization can compute, checked before
anything is generated, so that a design the toolchain cannot turn into code is refused with a
message naming the keys and the allowed range instead of failing deep inside a computation.

* **The sample rate resolves the plant.**  The fastest pole of the plant (2), lambda of
  s^2 + a1 s + a0, must satisfy |lambda|*Ts < pi.  Below that bound the sampled extended model
  (x1, x2, d) is observable from the position (no two of its modes alias: pathological sampling
  needs |Im lambda|*Ts = k*pi), so the ZOH observer's Ackermann gain exists, and the exact
  discretization computed in sample-time units (:func:`.zoh.zoh_data`) stays well conditioned
  for any Ts.
* **The zoh observer's polynomial is Hurwitz** (Routh-Hurwitz for s^3 + l1 s^2 + l2 s + l3:
  l1, l2, l3 > 0 and l1*l2 > l3): its poles are mapped to z = exp(rho*r_i*Ts), which places
  the observer only for stable r_i.  (euler and rk4 generate a non-Hurwitz observer with the
  gain-condition warning; ``--strict`` refuses it.)
* **Every folded constant is a number the C can hold**: the ZOH matrices (used by the zoh
  observer and by the implicit law), the Ackermann vectors and the roots times Ts (zoh) are
  finite and, unless 0, normal numbers of the design's precision.
"""
from __future__ import annotations

import functools
import math

from pt_codegen.core.precision import Precision
from pt_codegen.model.schemes import get_scheme
from pt_codegen.model.schemes.protocol import has_hook
from pt_codegen.model.zoh import zoh_data
from pt_codegen.core.spec import DesignError



def fastest_plant_pole(a0: float, a1: float) -> float:
    """|lambda| of the fastest root of s^2 + a1 s + a0 (a0, a1 > 0)."""
    disc = a1 * a1 - 4.0 * a0
    if disc >= 0.0:
        return (a1 + math.sqrt(disc)) / 2.0
    return math.sqrt(a0)


def _check_sampling(design, where: str) -> None:
    a0, a1, ts = design.param("a0"), design.param("a1"), design.Ts
    lam = fastest_plant_pole(a0, a1)
    if not lam * ts < math.pi:
        raise DesignError(
            f"{where}: keys 'plant.a0' = {a0!r}, 'plant.a1' = {a1!r} and 'design.Ts' = {ts!r}: the plant's fastest pole "
            f"|lambda| = {lam:.4g} 1/s is not resolved by the sample rate; allowed: |lambda|*Ts < pi, "
            f"here Ts < {math.pi / lam:.4g} s (or slower plant poles)")


def observer_polynomial(design) -> tuple[list[float], list[str]] | None:
    """The scheme's observer polynomial [1, a, b, c] with the design's values, and the keys of
    a, b, c (``observer.l1``...); None for a scheme without one."""
    scheme = get_scheme(design.scheme)
    if not has_hook(scheme, "observer_polynomial"):
        return None
    P = scheme.symbols()
    coeffs = scheme.observer_polynomial(P)
    values = [float(c.xreplace({sym: design.param(k) for k, sym in vars(P).items()})) for c in coeffs]
    names = {sym: k for k, sym in vars(P).items()}
    keys = []
    for c in coeffs[1:]:
        syms = sorted(c.free_symbols, key=str)
        keys.append(next((p for p in design.values if p.split(".", 1)[1] == names[syms[0]]), names[syms[0]]) if syms else str(c))
    return values, keys


def _check_hurwitz(design, where: str) -> None:
    found = observer_polynomial(design)
    if found is None:
        return
    (_, a, b, c), (ka, kb, kc) = found
    if not (a > 0 and b > 0 and c > 0 and a * b > c):
        raise DesignError(
            f"{where}: key '{kc}' = {c!r} must be below {ka}*{kb} = {a * b!r} "
            f"(Routh-Hurwitz: the zoh observer maps the roots of s^3 + a s^2 + b s + c, which must be stable; "
            f"allowed: {kc.split('.')[-1]} in (0, {a * b!r}))")


def _representable(x: float, single: bool) -> bool:
    p = Precision.SINGLE if single else Precision.DOUBLE
    lo, hi = p.min_normal, p.max
    return math.isfinite(x) and (x == 0.0 or lo <= abs(x) <= hi)


def _check_zoh_constants(design, where: str, observer: bool) -> None:
    """The ZOH model's constants (and, for the zoh ``observer``, its Ackermann vectors and
    roots) are numbers the C can hold."""
    found = observer_polynomial(design) if observer else None
    keys = "design.Ts, plant.a0, plant.a1, plant.b0" + (", " + ", ".join(found[1]) if found else "")
    # only the zoh observer reads the polynomial; the implicit law alone does not
    poly = found[0] if found else [1.0, 3.0, 3.0, 1.0]
    why = _zoh_problem(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts,
                       tuple(float(c) for c in poly), observer, design.precision == "single")
    if why:
        raise DesignError(f"{where}: keys {keys}: {why}")


@functools.lru_cache(maxsize=512)
def _zoh_problem(a0: float, a1: float, b0: float, ts: float, poly: tuple[float, ...], observer: bool,
                 single: bool) -> str:
    """Why the ZOH constants of these numbers cannot be used ('' when they can).  Cached: the
    mpmath computation takes ~15 ms, and a gain sweep validates many designs that share their
    plant model, sample time and observer polynomial."""
    try:
        data = zoh_data(a0, a1, b0, ts, list(poly), require_hurwitz=observer)
    except (ArithmeticError, ValueError) as exc:
        return f"the exact ZOH model cannot be computed for these values ({exc})"
    named = [(f"Phi_{i + 1}{j + 1}", x) for i, r in enumerate(data.phi) for j, x in enumerate(r)]
    named += [(f"Bd_{i + 1}", x) for i, x in enumerate(data.bd)]
    named += [(f"Gam_{i + 1}{j + 1}", x) for i, r in enumerate(data.gam) for j, x in enumerate(r)]
    if observer:
        named += [(f"Ack{k}_{i + 1}", x) for k, v in enumerate(data.ack) for i, x in enumerate(v)]
        named += [(f"NAck{k}_{i + 1}", x) for k, v in enumerate(data.nack) for i, x in enumerate(v)]
        named += [(f"root_r{i + 1}", x) for i, x in enumerate(data.real_roots)]
        named += [(f"root_{c}{i + 1}", x) for i, (a, b) in enumerate(data.complex_roots) for c, x in (("a", a), ("h", b / 2))]
    for name, x in named:
        if not _representable(x, single):
            what = "float32" if single else "double"
            return (f"the ZOH observer's constant {name} = {x!r} is not a normal {what} number (overflow or "
                    "underflow); bring these values closer to the presets'")
    return ""


def check_feasible(design, where: str) -> None:
    """Raise :class:`DesignError` when ``design`` cannot be discretized (see module docstring)."""
    _check_sampling(design, where)
    if design.discretization == "zoh":
        _check_hurwitz(design, where)
    predictive = design.controller == "implicit" and has_hook(get_scheme(design.scheme), "sampled_controller")
    if design.discretization == "zoh" or predictive:  # what discretize.build_step computes the ZOH model for
        _check_zoh_constants(design, where, observer=design.discretization == "zoh")
