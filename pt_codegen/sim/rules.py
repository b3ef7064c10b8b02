"""The verdict rules fixed before any run (issue 21, item 4), in one place: the reproduction
judges its runs by them and ``tune`` penalises its candidates by them (:func:`violations`).

They live in ``sim`` (below ``tune`` and ``reports`` in the layer contract) so that both import
the one definition; no rule is typed anywhere else.

Every rule judges one run over its *judged window*: from the scheme's prescribed convergence
time (``metric_times(design)[1]``: T2, or FTESO-CSMC's ``evaluation.t_ctrl``) to the end of the
run.  A run is **flagged** -- its figures may measure something else than the law -- when

* it diverged (:data:`DIVERGED_E1`, :data:`DIVERGED_DTILDE`);
* its command touches a command limit inside the judged window, or sits at one for more than
  :data:`LIMIT_TOTAL_S` in total over the whole run, unless its law has anti-windup
  (:data:`ANTI_WINDUP`: no law of this build has one);
* it does not converge: max |e1| over the judged window above the band, :data:`BAND_FRACTION`
  of the reference amplitude (half the peak-to-peak of x_d over the window: the reference is an
  input, fixed before the run), or not stationary: the maxima of |e1| over the two halves of the
  window differ by more than :data:`STATIONARY_TOLERANCE` of the larger (both below
  :data:`STATIONARY_FLOOR` of the band count as stationary: a hundredth of the band is far
  below what the check is for, a run still settling toward the band's edge);
* the sliding precondition |d - d_hat| < switching gain (:data:`SWITCHING_GAIN`) fails on more
  than :data:`SLIDING_FRACTION` of the judged window's samples.

Each verdict is given twice: with every run, and without flagged runs (a verdict resting on a
flagged run reads "not evaluated").  :func:`judge` computes the figures and the flags of a run.

:func:`violations` states each rule once, as how far a run's figures break it (0 when the rule
holds, > 0 exactly when it flags); :func:`flags` flags the kinds whose violation is positive, so
the report's flags and ``tune``'s graded penalty cannot disagree.
"""
from __future__ import annotations

import math

import numpy as np

from pt_codegen.sim import metrics

#: The schemes by name (``design.scheme``).
OURS, SPTESO, FTESO = "pteso_ptsmc", "spteso_ptnsmc", "fteso_csmc"

#: Divergence: a series not finite, max |e1| above DIVERGED_E1 um (about 3x the stage's 380 um
#: travel), or |d - d_hat| after T1 above DIVERGED_DTILDE times the largest |d|.
DIVERGED_E1 = 1e3
DIVERGED_DTILDE = 1e3
#: Time at a command limit allowed over the whole run [s] (none inside the judged window).
LIMIT_TOTAL_S = 1e-3
#: Convergence band: this share of the reference amplitude, from the judged window's start on.
BAND_FRACTION = 0.05
#: Stationarity: the two halves' maxima agree within this share of the larger one ...
STATIONARY_TOLERANCE = 0.2
#: ... or both lie below this share of the band.
STATIONARY_FLOOR = 0.01
#: Sliding precondition: allowed share of the judged window's samples with |d - d_hat| >= gain.
SLIDING_FRACTION = 0.05
#: The switching gain of each scheme's sliding-mode law (the gain the precondition names).
SWITCHING_GAIN = {OURS: "k2", SPTESO: "k4", FTESO: "k6"}
#: Schemes whose law has anti-windup (exempt from the limit rule): none in this build.
ANTI_WINDUP: frozenset[str] = frozenset()

#: Flag kinds, in the order a reason lists them.  The convergence claim judges "band" and
#: "stationary" itself, so it sets aside only the others (:data:`NOT_CONVERGENCE`).
KINDS = ("diverged", "limit", "band", "stationary", "sliding")
NOT_CONVERGENCE = ("diverged", "limit", "sliding")

#: The rules as the report prints them.
RULES = (
    "judged window: from the scheme's prescribed convergence time (T2; FTESO-CSMC: evaluation.t_ctrl) to the end of "
    "the run",
    f"diverged: a series is not finite, or max abs(e1) > {DIVERGED_E1:g} um, or max abs(d - d_hat) after T1 > "
    f"{DIVERGED_DTILDE:g} x max abs(d)",
    f"limit: the command touches a command limit in the judged window, or sits at one for more than "
    f"{1e3 * LIMIT_TOTAL_S:g} ms in total, unless the law has anti-windup (none here)",
    f"band: max abs(e1) over the judged window above {100 * BAND_FRACTION:g} % of the reference amplitude (half the "
    "peak-to-peak of x_d over the window)",
    f"stationary: the maxima of abs(e1) over the two halves of the judged window differ by more than "
    f"{100 * STATIONARY_TOLERANCE:g} % of the larger (not checked when both are below {100 * STATIONARY_FLOOR:g} % "
    "of the band)",
    f"sliding: abs(d - d_hat) >= the switching gain ({', '.join(f'{s} {k}' for s, k in SWITCHING_GAIN.items())}) "
    f"on more than {100 * SLIDING_FRACTION:g} % of the judged window's samples",
)


def diverged(t, x1, xd, u, d, dhat, t_obs: float) -> bool:
    """The divergence rule (``t_obs``: from when d_hat is judged, T1)."""
    if not all(np.all(np.isfinite(s)) for s in (x1, u, dhat)):
        return True
    if metrics.peak(np.asarray(x1) - np.asarray(xd)) > DIVERGED_E1:
        return True
    dmax = metrics.peak(d)
    return bool(metrics.mpte(t, np.asarray(d) - np.asarray(dhat), t_obs, None) > DIVERGED_DTILDE * max(dmax, 1.0))


def at_limit(u, limits: tuple[float, float] | None) -> np.ndarray:
    """Which samples' command sits at a command limit (the clamp's exact output counts)."""
    u = np.asarray(u)
    if limits is None:
        return np.zeros(u.shape, dtype=bool)
    return (u <= limits[0]) | (u >= limits[1])


def sample_time(t) -> float:
    """The series' sample spacing (the median step: exact for uniform series)."""
    t = np.asarray(t)
    return float(np.median(np.diff(t))) if t.size > 1 else 0.0


def limit_figures(t, u, limits, t_from: float) -> dict[str, float]:
    """Time at a limit over the run [s], samples at a limit in the judged window, and the
    judged window's samples."""
    hit = at_limit(u, limits)
    w = metrics.window_mask(np.asarray(t), t_from, None)
    return {"limit_time": float(np.sum(hit)) * sample_time(t), "limit_samples_judged": int(np.sum(hit & w)),
            "samples_judged": int(np.sum(w))}


def convergence_figures(t, e1, xd, t_from: float) -> dict[str, float]:
    """The band, max |e1| over the judged window and over each of its halves."""
    t, e1, xd = np.asarray(t), np.asarray(e1), np.asarray(xd)
    w = metrics.window_mask(t, t_from, None)
    amp = 0.5 * float(np.ptp(xd[w])) if np.any(w) else 0.0
    mid = 0.5 * (t_from + float(t[-1]))
    return {"band": BAND_FRACTION * amp, "max_abs_e1_judged": metrics.mpte(t, e1, t_from, None),
            "max_abs_e1_first_half": metrics.mpte(t, e1, t_from, mid), "max_abs_e1_second_half": metrics.mpte(t, e1, mid, None)}


def sliding_figures(t, d, dhat, gain: float | None, t_from: float) -> dict[str, float]:
    """The switching gain, the share of judged samples with |d - d_hat| >= it, and the
    (1 - SLIDING_FRACTION) quantile of |d - d_hat| over them: the gain the precondition would
    need (nan without a gain)."""
    if gain is None:
        return {"switching_gain": float("nan"), "sliding_violated_fraction": float("nan"),
                "dtilde_quantile": float("nan")}
    w = metrics.window_mask(np.asarray(t), t_from, None)
    dt = np.abs(np.asarray(d) - np.asarray(dhat))[w]
    frac = float(np.mean(~(dt < gain))) if dt.size else float("nan")
    q = float(np.quantile(dt, 1.0 - SLIDING_FRACTION)) if dt.size and np.all(np.isfinite(dt)) else float("nan")
    return {"switching_gain": float(gain), "sliding_violated_fraction": frac, "dtilde_quantile": q}


def _excess(value: float, limit: float) -> float:
    """How far ``value`` lies above ``limit``, relative to ``limit`` (0 at or below it; 1 when
    either is not finite or the limit is not positive and the value exceeds it)."""
    if value <= limit:
        return 0.0
    if not (math.isfinite(value) and math.isfinite(limit)) or limit <= 0:
        return 1.0
    return value / limit - 1.0


def violations(m: dict, anti_windup: bool = False) -> dict[str, float]:
    """How far a run's figures ``m`` (from :func:`judge`) break each rule: kind -> amount, 0 when
    the rule holds and > 0 exactly when it flags the run.  Graded, so that a search can move
    away from a rule: diverged 1; limit: the judged window's share of samples at a limit plus the
    relative excess of the time at a limit over :data:`LIMIT_TOTAL_S`; band: the relative excess
    of max |e1| over the band; stationary: the smaller of the halves' relative difference above
    :data:`STATIONARY_TOLERANCE` and their maximum's relative excess over the floor (both must
    fail); sliding: the share of judged samples breaking the precondition above
    :data:`SLIDING_FRACTION`, plus the relative excess of the (1 - SLIDING_FRACTION) quantile of
    |d - d_hat| over the switching gain (the share alone stops grading near 1; the quantile
    tells how far the gain falls short; nan share: not judged, 0)."""
    out = {k: 0.0 for k in KINDS}
    out["diverged"] = 1.0 if m["diverged"] else 0.0
    if not anti_windup:
        n = max(int(m.get("samples_judged", 0)), 1)
        out["limit"] = m["limit_samples_judged"] / n + _excess(m["limit_time"], LIMIT_TOTAL_S * (1 + 1e-9))
    out["band"] = _excess(m["max_abs_e1_judged"], m["band"])
    a, b = m["max_abs_e1_first_half"], m["max_abs_e1_second_half"]
    top = max(a, b)
    rel = abs(a - b) / top if top > 0 else (0.0 if top == 0 else float("nan"))
    out["stationary"] = min(_excess(rel, STATIONARY_TOLERANCE) if rel == rel else 1.0,
                            _excess(top, STATIONARY_FLOOR * m["band"]) if top == top else 1.0)
    f, q = m["sliding_violated_fraction"], m.get("dtilde_quantile", float("nan"))
    if f == f and f > SLIDING_FRACTION:
        out["sliding"] = f - SLIDING_FRACTION + (_excess(q, m["switching_gain"]) if q == q else 1.0)
    return out


def flags(m: dict, anti_windup: bool = False) -> dict[str, str]:
    """The flags of a run's figures ``m`` (from :func:`judge`): kind -> why, for every kind whose
    :func:`violations` is positive."""
    v = violations(m, anti_windup)
    a, b = m["max_abs_e1_first_half"], m["max_abs_e1_second_half"]
    why = {
        "diverged": lambda: "diverged",
        "limit": lambda: (f"u at a command limit {1e3 * m['limit_time']:.3g} ms in total, "
                          f"{m['limit_samples_judged']} samples in the judged window"),
        "band": lambda: (f"max abs(e1) from t = {m['t_judged']:g} s {m['max_abs_e1_judged']:.3g} um outside the band "
                         f"{m['band']:.3g} um"),
        "stationary": lambda: f"not stationary: max abs(e1) {a:.3g} then {b:.3g} um over the judged window's halves",
        "sliding": lambda: (f"abs(d - d_hat) >= {m.get('switching_gain_key') or 'the switching gain'} = "
                            f"{m['switching_gain']:.3g} on {100 * m['sliding_violated_fraction']:.3g} % of the judged "
                            "samples"),
    }
    return {kind: why[kind]() for kind in KINDS if v[kind] > 0}


def judge(scheme: str, design, t, e1, xd, u, d, dhat, x1, t_obs: float, t_from: float) -> dict:
    """Every rule's figures for one run of ``scheme``'s ``design`` judged from ``t_from``
    (d_hat from ``t_obs``), and its flags: ``flags`` (kind -> why) and ``flagged`` (the reasons)."""
    key = SWITCHING_GAIN.get(scheme)
    gain = design.param(key) if key else None
    m = {"t_judged": float(t_from), "switching_gain_key": key or "",
         "diverged": diverged(t, x1, xd, u, d, dhat, t_obs)}
    m.update(limit_figures(t, u, design.limits, t_from))
    m.update(convergence_figures(t, e1, xd, t_from))
    m.update(sliding_figures(t, d, dhat, gain, t_from))
    m["flags"] = flags(m, scheme in ANTI_WINDUP)
    m["flagged"] = "; ".join(m["flags"].values())
    return m


def reason(m: dict, ignore: tuple[str, ...] = ()) -> str:
    """Why a run with figures ``m`` is flagged (its kinds not in ``ignore``), "" when it is not."""
    fl = m.get("flags") or {}
    return "; ".join(why for kind, why in fl.items() if kind not in ignore)
