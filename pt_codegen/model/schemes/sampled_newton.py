"""The implicit law's Newton iteration in numbers (numpy, double and extended precision): its
worst error over a design's range of h and |r|, and the smallest iteration count that meets
NEWTON_RTOL.  Split from :mod:`.sampled_law` (which re-exports these names), where the
symbolic residual and the start live."""
from __future__ import annotations

import functools
import math
from typing import Callable

import numpy as np
import sympy as sp

from pt_codegen.model.schemes import sampled_law as _law
from pt_codegen.model.schemes.sampled_law import NEWTON_RTOL, R_RANGE, Residual, newton_start


def _newton_functions(res: Residual, gains: dict) -> tuple[Callable, Callable]:
    """(start(r, h), step(z, r, h)): the law's Newton start and one Newton step, numpy."""
    args = (res.z, res.s0, res.delta, res.h)
    Rf = sp.lambdify(args, res.R.xreplace(gains), "numpy")
    dRf = sp.lambdify(args, res.dR.xreplace(gains), "numpy")
    start = sp.lambdify((sp.Symbol("r"), res.h), newton_start(res, sp.Symbol("r"), res.h).xreplace(gains), "numpy")

    def step(z: np.ndarray, r: np.ndarray, h: np.ndarray) -> np.ndarray:
        zero = np.zeros_like(r)
        return z - Rf(z, r, zero, h) / dRf(z, r, zero, h)

    return start, step


def newton_numeric(res: Residual, gains: dict, h: np.ndarray, r: np.ndarray, n: int) -> np.ndarray:
    """The law's Newton iterate z_n (double precision, numpy) for arrays h, r."""
    start, step = _newton_functions(res, gains)
    z = start(r, h)
    for _ in range(n):
        z = step(z, r, h)
    return z


def _grid(h_range: tuple[float, float], r_range: tuple[float, float], points: int) -> tuple[np.ndarray, np.ndarray]:
    hs = np.geomspace(*h_range, 41)
    rs = np.geomspace(*r_range, points)
    return tuple(a.ravel() for a in np.meshgrid(hs, rs))


def newton_error(res: Residual, gains: dict, h_range: tuple[float, float], n: int,
                 r_range: tuple[float, float] = R_RANGE, points: int = 400, root: np.ndarray | None = None) -> float:
    """Worst relative error |z_n - root|/|root| of the double-precision iteration over a log grid
    of h in ``h_range`` and |r| in ``r_range`` (the law is odd in r); the root by 60 steps in
    extended precision (numpy longdouble), or ``root`` when given (on the same grid)."""
    H, Rr = _grid(h_range, r_range, points)
    if root is None:
        root = _root(res, gains, H, Rr)
    return _worst_relative(newton_numeric(res, gains, H, Rr, n), root)


def _root(res: Residual, gains: dict, H: np.ndarray, Rr: np.ndarray) -> np.ndarray:
    """The backward-Euler root on the grid: 60 Newton steps in extended precision."""
    return newton_numeric(res, gains, H.astype(np.longdouble), Rr.astype(np.longdouble), 60)


def _worst_relative(z: np.ndarray, root: np.ndarray) -> float:
    return float(np.max(np.abs(z - root) / np.abs(root)))


def newton_iterations(res: Residual, gains: dict, h_range: tuple[float, float], rtol: float = NEWTON_RTOL) -> tuple[int, float]:
    """(n, error): the smallest n <= NEWTON_MAX whose worst relative error is <= rtol.  A pure
    function of its arguments and of NEWTON_MAX and R_RANGE, so remembered per process (a design
    is lowered several times: the step, the sampled-data conditions, verify)."""
    key = tuple(sorted(((str(k), k, v) for k, v in gains.items()), key=lambda kv: kv[0]))
    # the limits read at call time from sampled_law, where they are stated (and a test may lower them)
    return _newton_iterations(res, key, tuple(float(x) for x in h_range), float(rtol), _law.NEWTON_MAX, _law.R_RANGE)


@functools.lru_cache(maxsize=256)
def _newton_iterations(res: Residual, gains_key: tuple, h_range: tuple[float, float], rtol: float,
                       n_max: int, r_range: tuple[float, float]) -> tuple[int, float]:
    gains = {k: v for _, k, v in gains_key}
    H, Rr = _grid(h_range, r_range, 400)
    root = _root(res, gains, H, Rr)
    # z_n by one more step from z_(n-1): the same operations as newton_error(..., n), lambdified once.
    start, step = _newton_functions(res, gains)
    z = start(Rr, H)
    err = math.inf
    for n in range(1, n_max + 1):
        z = step(z, Rr, H)
        err = _worst_relative(z, root)
        if err <= rtol:
            return n, err
    return n_max, err
