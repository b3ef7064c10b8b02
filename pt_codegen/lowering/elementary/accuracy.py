"""The stated accuracy of the generated elementary functions, measured against mpmath.

For each function and format: the largest error in ulps of the exact value (``|y - f(x)| /
ulp(f(x))``) over a dense sweep of the domain (evenly spaced points) and random points (random
sign, exponent and significand, so small arguments are covered too), the generated op list
evaluated exactly in the format (:mod:`.evaluate`).  The exact values: mpmath at 40 digits;
for float32 sweeps of a million points, the float64 C library (within 1 double ulp, i.e. 2^-29
float32 ulps, of the exact value), checked against mpmath on a random subset of the points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath as mp
import numpy as np

from pt_codegen.lowering.elementary.evaluate import evaluate
from pt_codegen.lowering.elementary.formats import FORMATS
from pt_codegen.lowering.elementary.functions import _exp_thresholds, build, reduction_limit

_MP = {"exp": mp.exp, "expm1": mp.expm1, "cos": mp.cos, "sin": mp.sin, "tanh": mp.tanh}
_NP = {"exp": np.exp, "expm1": np.expm1, "cos": np.cos, "sin": np.sin, "tanh": np.tanh}


def domain(name: str, precision: str) -> tuple[float, float]:
    """The interval the sweep covers: where the function is neither constant nor NaN by rule."""
    fmt = FORMATS[precision]
    if name in ("exp", "expm1"):
        over, under = _exp_thresholds(fmt)
        return under, over
    if name in ("cos", "sin"):
        lim = reduction_limit(precision)
        return -lim, lim
    return (-10.0, 10.0) if precision == "single" else (-20.0, 20.0)


@dataclass
class Accuracy:
    name: str
    precision: str
    lo: float
    hi: float
    points: int
    max_ulp: float
    worst_x: float
    mpmath_checked: int
    mpmath_max_diff_ulp: float  # float32: |libm double - mpmath| on the subset, in float32 ulps


def _points(lo: float, hi: float, dense: int, random: int, seed: int, fmt) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = np.linspace(lo, hi, dense)
    top = math.log2(max(abs(lo), abs(hi)))
    mags = 2.0 ** rng.uniform(-40.0, top, random)
    b = np.where(rng.random(random) < 0.5, -mags, mags)
    b = b[(b >= lo) & (b <= hi)]
    dt = np.float32 if fmt.p == 24 else np.float64
    return np.concatenate([a, b]).astype(dt)


def _ulps(y: np.ndarray, exact: np.ndarray, fmt) -> np.ndarray:
    ax = np.abs(exact)
    e = np.floor(np.log2(np.maximum(ax, 2.0 ** fmt.emin)))
    ulp = 2.0 ** (e - fmt.p + 1)
    return np.abs(y.astype(np.float64) - exact) / ulp


def _mp_values(name: str, xs) -> np.ndarray:
    with mp.workdps(40):
        return np.array([float(_MP[name](mp.mpf(float(x)))) for x in xs])


def _mp_ulps(name: str, xs, ys, fmt) -> np.ndarray:
    """|y - f(x)| / ulp(f(x)) computed in mpmath (for double: no rounding of the exact value)."""
    out = np.empty(len(xs))
    with mp.workdps(40):
        for i, (x, y) in enumerate(zip(xs, ys)):
            ex = _MP[name](mp.mpf(float(x)))
            out[i] = float(abs(mp.mpf(float(y)) - ex) / mp.mpf(fmt.ulp(float(ex))))
    return out


def measure(name: str, precision: str, dense: int | None = None, random: int | None = None,
            seed: int = 20261215, check: int = 4000, span: tuple[float, float] | None = None,
            excess: bool = False) -> Accuracy:
    """Measure the error of the generated ``name`` in ``precision`` (see the module docstring);
    ``excess``: evaluated as under ``FLT_EVAL_METHOD != 0`` (:func:`.evaluate.evaluate`)."""
    fmt = FORMATS[precision]
    single = fmt.p == 24
    dense = dense if dense is not None else (1 << 20 if single else 20000)
    random = random if random is not None else (1 << 18 if single else 20000)
    lo, hi = span if span is not None else domain(name, precision)
    x = _points(lo, hi, dense, random, seed, fmt)
    ops, res = build(name, precision)
    y = evaluate(ops, res, {"x": x}, precision, excess)
    if single:
        exact = _NP[name](x.astype(np.float64))
        idx = np.random.default_rng(seed + 1).choice(len(x), size=min(check, len(x)), replace=False)
        mpv = _mp_values(name, x[idx])
        diff = float(np.max(_ulps(exact[idx], mpv, fmt)))
        nchk = len(idx)
        err = _ulps(y, exact, fmt)
    else:
        err = _mp_ulps(name, x, y, fmt)
        diff, nchk = 0.0, len(x)
    i = int(np.argmax(err))
    return Accuracy(name, precision, lo, hi, len(x), float(err[i]), float(x[i]), nchk, diff)
