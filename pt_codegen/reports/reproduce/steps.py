"""The continuous-time comparison across the integration step h (section 4.1, sim-a, first x0).

The SPTESO's zeta3*sign(xt1) is discontinuous: any fixed step leaves a band of about
0.71*zeta3*h (RK4) in d - d_hat after T1, which tends to 0 with h, while the PTESO's error is
the continuous design's and does not depend on h.  So a continuous-time comparison of the two
observers depends on h: this module gives the curve over h, the h where the two cross (log-log
interpolation between the bracketing steps), and the verdicts that change with h.
"""
from __future__ import annotations

import math

from pt_codegen.reports.reproduce.paper import LABELS, OURS, SPTESO
from pt_codegen.reports.reproduce.run import CONTINUOUS_CAPS, Results, flag_reason

#: What the step table compares: (metric key, what it is, unit).
COMPARED = (("max_abs_dtilde_after_T1", "max abs(d - d_hat), t >= T1", "um/s^2"),
            ("max_abs_e1_after_T2", "max abs(e1), t >= T2", "um"))


def _value(res: Results, scheme: str, h: float, key: str) -> float | None:
    r = res.step_run(scheme, h)
    if r is None or r.error or flag_reason(r):
        return None
    return r.metrics.get(key)


def curve(res: Results, key: str) -> list[tuple[float, float, float]]:
    """(h, proposed, SPTESO) for every h where both runs exist and are not flagged, largest h first."""
    out = []
    for h in sorted(res.config.step_hs, reverse=True):
        a, b = _value(res, OURS, h, key), _value(res, SPTESO, h, key)
        if a is not None and b is not None:
            out.append((h, a, b))
    return out


def crossing(points: list[tuple[float, float, float]]) -> float | None:
    """The h where SPTESO's figure equals the proposed scheme's, log-log interpolated between
    the first pair of steps that bracket it; None when the order never changes."""
    for (h1, a1, b1), (h2, a2, b2) in zip(points, points[1:]):
        g1, g2 = math.log(b1 / a1), math.log(b2 / a2)
        if g1 == 0:
            return h1
        if g1 * g2 < 0 or g2 == 0:
            return math.exp(math.log(h1) + g1 * (math.log(h2) - math.log(h1)) / (g1 - g2))
    return None


def extrapolated_crossing(points: list[tuple[float, float, float]]) -> float | None:
    """Where the log-log line through the two smallest steps would cross (below the table),
    when the order has not changed yet but the gap is closing; else None."""
    if len(points) < 2 or crossing(points) is not None:
        return None
    (h1, a1, b1), (h2, a2, b2) = points[-2:]
    g1, g2 = math.log(b1 / a1), math.log(b2 / a2)
    if g1 * g2 <= 0 or abs(g2) >= abs(g1):
        return None
    x1, x2 = math.log(h1), math.log(h2)
    return math.exp(x2 - g2 * (x1 - x2) / (g1 - g2))


def dependence(res: Results, key: str) -> str:
    """One sentence for a continuous-time verdict "proposed < SPTESO" on ``key``: whether it
    changes with h (from the step table), and where; "" without a step table."""
    pts = curve(res, key)
    if len(pts) < 2:
        return ""
    holds = [h for h, a, b in pts if a < b]
    fails = [h for h, a, b in pts if not a < b]
    where = "sim-a, x0 = " + str(list(res.config.x0s[0]))
    if not fails or not holds:
        return (f"does not change with h over the step table ({where}: "
                f"{'holds' if not fails else 'does not hold'} at h = {', '.join(f'{h:g}' for h, _, _ in pts)} s)")
    h_x = crossing(pts)
    return (f"DEPENDS ON h ({where}): holds at h = {', '.join(f'{h:g}' for h in holds)} s, does not hold at "
            f"h = {', '.join(f'{h:g}' for h in fails)} s" + (f"; the two cross at h = {h_x:.3g} s" if h_x else ""))


def _cell(res: Results, scheme: str, h: float, key: str) -> str:
    """One step-table cell: the run's figure (and why it is flagged), failed, or - when missing."""
    r = res.step_run(scheme, h)
    if r is None:
        return "-"
    if r.error:
        return "failed"
    why = flag_reason(r)
    return f"{r.metrics[key]:.3g}" + (f" (flagged: {why})" if why else "")


def table(res: Results) -> dict | None:
    """The step table for ``templates/reports/reproduce/steps.md.j2``: its head, one row per h
    (largest first), and per compared figure the crossing h (interpolated, else extrapolated);
    None without step runs."""
    if not res.steps:
        return None
    hs = sorted(res.config.step_hs, reverse=True)
    head = ["h [s]"] + [f"{LABELS[s]}: {what} [{unit}]" for _, what, unit in COMPARED for s in (OURS, SPTESO)]
    rows = [[f"{h:g}"] + [_cell(res, s, h, key) for key, _, _ in COMPARED for s in (OURS, SPTESO)] for h in hs]
    crossings = []
    for key, what, _ in COMPARED:
        pts = curve(res, key)
        crossings.append({"what": what, "h_x": crossing(pts), "h_e": extrapolated_crossing(pts)})
    return {"x0": str(list(res.config.x0s[0])), "head": head, "rows": rows, "crossings": crossings,
            "caps": ", ".join(f"{k.split('.')[1]} <= {v:g}" for k, v in CONTINUOUS_CAPS.items())}
