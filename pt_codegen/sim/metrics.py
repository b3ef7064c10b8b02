"""Performance figures of a simulated run, computed on the samples given.

Integrals use the trapezoidal rule over the given time grid; time in ITAE is measured from
the start of the run (t = 0).  Every figure can be restricted to a window [t0, t1] (both ends
included, to within 1e-12 s); ``None`` leaves that end open.
"""
from __future__ import annotations

import numpy as np

_EPS = 1e-12


def window_mask(t: np.ndarray, t0: float | None = None, t1: float | None = None) -> np.ndarray:
    """Boolean mask of the samples with t0 <= t <= t1."""
    t = np.asarray(t, dtype=float)
    mask = np.ones(t.shape, dtype=bool)
    if t0 is not None:
        mask &= t >= t0 - _EPS
    if t1 is not None:
        mask &= t <= t1 + _EPS
    return mask


def iae(t: np.ndarray, e: np.ndarray, t0: float | None = None, t1: float | None = None) -> float:
    """Integral of |e| dt over [t0, t1] (trapezoidal)."""
    m = window_mask(t, t0, t1)
    return float(np.trapezoid(np.abs(np.asarray(e)[m]), np.asarray(t)[m]))


def itae(t: np.ndarray, e: np.ndarray, t0: float | None = None, t1: float | None = None) -> float:
    """Integral of t*|e| dt over [t0, t1] (trapezoidal; t from the start of the run)."""
    m = window_mask(t, t0, t1)
    tt = np.asarray(t)[m]
    return float(np.trapezoid(tt * np.abs(np.asarray(e)[m]), tt))


def mpte(t: np.ndarray, e: np.ndarray, t0: float | None = None, t1: float | None = None) -> float:
    """Maximum position tracking error: max |e| over [t0, t1] (nan when no sample is there)."""
    m = window_mask(t, t0, t1)
    return float(np.max(np.abs(np.asarray(e)[m]))) if m.any() else float("nan")


def total_variation(u: np.ndarray) -> float:
    """Sum of |u[k+1] - u[k]|."""
    return float(np.sum(np.abs(np.diff(u))))


def total_variation_in(t: np.ndarray, u: np.ndarray, t0: float | None = None, t1: float | None = None) -> float:
    """Total variation of the samples of u inside [t0, t1]."""
    return total_variation(np.asarray(u)[window_mask(t, t0, t1)])


def rms(u: np.ndarray) -> float:
    """Root mean square of the samples."""
    return float(np.sqrt(np.mean(np.square(u))))


def peak(u: np.ndarray) -> float:
    """max |u| of the samples."""
    return float(np.max(np.abs(u)))


def sign_flip_fraction(u: np.ndarray) -> float:
    """Fraction of consecutive increments of u that change sign: about 0 for a smooth sampled
    signal, near 1 for Nyquist chattering (the increments alternate every sample)."""
    du = np.diff(np.asarray(u, dtype=float))
    du = du[du != 0.0]
    if du.size < 2:
        return 0.0
    return float(np.mean(np.sign(du[1:]) != np.sign(du[:-1])))


def max_after(t: np.ndarray, x: np.ndarray, t0: float) -> float:
    """max |x| over t >= t0 (nan when no sample is there)."""
    return mpte(t, x, t0, None)


def last_exit_time(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """The last sample time at which |e| > band (0.0 if never): a settling time."""
    out = np.nonzero(np.abs(np.asarray(e)) > band)[0]
    return float(np.asarray(t)[out[-1]]) if out.size else 0.0


def summary(t, e1, d, dhat, u, T1: float, T2: float) -> dict[str, float]:
    """The figures of issue item 8 for one run."""
    return {
        "max_abs_e1_after_T2": max_after(t, e1, T2),
        "max_abs_dtilde_after_T1": max_after(t, d - dhat, T1),
        "iae": iae(t, e1),
        "itae": itae(t, e1),
        "u_peak": peak(u),
        "u_rms": rms(u),
        "u_total_variation": total_variation(u),
    }
