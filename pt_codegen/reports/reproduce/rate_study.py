"""The SPTESO-PTNSMC 20 Hz run on the stage (issue 21, item 5): can the observer follow d'?

After T1 the SPTESO's last equation (38) is xh3' = zeta3*[xt1]^alpha3; with Table 1's alpha3 = 0
that is zeta3*sign(xt1), so d_hat moves at most at the rate zeta3 (the observer's rate bound).
Where the stage's lumped disturbance changes faster, |d'| > zeta3, d_hat falls behind, and when
|d - d_hat| exceeds the switching gain k4 the sliding precondition of (40) fails.

The study runs on the sweep engine (the generated step at Ts on the simulated stage in C, the
same closed loop as the experiment, bit for bit: docs/sweep.md) with the 20 Hz sine as the
scenario's reference: the Table 1 design (the fixed law), and a grid of zeta3 x k4 around it.
Each point is judged by :mod:`.rules` (on the true error x1 - x_d: the trace holds no sensor
reading) and by the scheme's checkable gating conditions (the sweep's ``holds:*`` columns).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pt_codegen.design.design import Design
from pt_codegen.model.signals import SIGNALS
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.paper import SPTESO, TABLE_2
from pt_codegen.sweep.engine import make_context
from pt_codegen.sweep.plan import Axis, Plan
from pt_codegen.sweep.worker import run_chunk

SIGNAL = "sine20"
#: The scan: factors on Table 1's zeta3 and k4.
ZETA3_FACTORS = tuple(float(f) for f in np.geomspace(0.1, 1000.0, 13))
K4_FACTORS = (0.5, 1.0, 2.0, 4.0, 8.0)


@dataclass
class Study:
    """The study's figures: the base run's series and figures, and one row per scan point."""

    zeta3: float
    k4: float
    t: np.ndarray
    d_rate: np.ndarray            # |d'| of the stage [um/s^3] over each sample (per_sample_rate)
    dhat_rate: np.ndarray         # |d_hat'| of the observer over each sample
    dtilde: np.ndarray            # |d - d_hat| [um/s^2]
    base: dict = field(default_factory=dict)
    scan: list[dict] = field(default_factory=list)
    factors: tuple = ((), ())     # the scan's zeta3 and k4 factors


def per_sample_rate(x: np.ndarray, Ts: float) -> np.ndarray:
    """|x[k+1] - x[k]|/Ts: the rate over the sample that starts at t_k (the last repeats)."""
    r = np.abs(np.diff(x)) / Ts
    return np.append(r, r[-1:]) if r.size else np.zeros_like(x)


def scenario_design(design: Design, t_end: float) -> Design:
    """``design`` with the 20 Hz sine of :data:`SIGNALS` as its scenario's reference."""
    sig = SIGNALS[SIGNAL]
    (c,) = sig.components
    return design.with_values(scenario__xd_amplitude=c.amplitude, scenario__xd_frequency=c.frequency,
                              scenario__xd_phase=float(c.phase), scenario__xd_offset=sig.offset, scenario__t_end=t_end)


def _runs(design: Design, zetas: tuple[float, ...], k4s: tuple[float, ...], seed: int) -> tuple[Plan, dict]:
    plan = Plan((Axis("observer.zeta3", zetas), Axis("controller.k4", k4s)), None, seed)
    ctx = make_context(design, plan, False, None, "all", True, "stage")
    return plan, run_chunk(ctx, 0, len(plan))


def _judge(design: Design, point: dict, tr: np.ndarray, holds: dict) -> dict:
    """The rules' figures and flags of one trace, and whether its gating conditions hold."""
    d = design.with_values(observer__zeta3=point["observer.zeta3"], controller__k4=point["controller.k4"])
    t, x1, xd, u, dhat, dist = tr[:, 0], tr[:, 1], tr[:, 3], tr[:, 4], tr[:, 5], tr[:, 6]
    m = rules.judge(SPTESO, d, t, x1 - xd, xd, u, dist, dhat, x1, d.param("T1"), d.param("T2"))
    t2 = d.param("T2")
    row = {"zeta3": point["observer.zeta3"], "k4": point["controller.k4"], "flags": m["flags"],
           "sliding_violated_fraction": m["sliding_violated_fraction"], "max_abs_e1_judged": m["max_abs_e1_judged"],
           "mpte": float(np.max(np.abs(x1 - xd)[t >= 0.2 - 1e-12])) if t[-1] >= 0.2 else math.nan,
           "admissible": all(v is not False for v in holds.values()),
           "failing_conditions": sorted(k for k, v in holds.items() if v is False)}
    row["limit_samples_judged"] = m["limit_samples_judged"]
    row["t1"], row["t2"] = d.param("T1"), t2
    return row


def study(design: Design, t_end: float = 1.0, seed: int = 1, zeta3_factors=ZETA3_FACTORS,
          k4_factors=K4_FACTORS) -> Study:
    """The base run of ``design`` (SPTESO-PTNSMC, Table 1) on the 20 Hz sine and the zeta3 x k4 scan."""
    base = scenario_design(design, t_end)
    z0, k0 = base.param("zeta3"), base.param("k4")
    if base.param("alpha3") != 0.0:
        raise ValueError(f"{design.name}: alpha3 = {base.param('alpha3')!r}; the rate bound zeta3 holds for alpha3 = 0")
    plan, cols = _runs(base, (z0,), (k0,), seed)
    tr = cols["traces"][0]
    t, Ts = tr[:, 0], base.Ts
    st = Study(z0, k0, t, per_sample_rate(tr[:, 6], Ts), per_sample_rate(tr[:, 5], Ts), np.abs(tr[:, 6] - tr[:, 5]))
    after = t >= base.param("T1") - 1e-12
    holds = {k: cols["columns"][k][0] for k in cols["columns"] if k.startswith("holds:")}
    st.base = _judge(base, plan.point(0), tr, holds)
    st.base.update({"max_abs_d_rate_after_T1": float(np.max(st.d_rate[after])),
                    "share_d_rate_above_zeta3": float(np.mean(st.d_rate[after] > z0)),
                    "max_abs_dhat_rate_after_T1": float(np.max(st.dhat_rate[after])),
                    "paper_mpte": TABLE_2[SIGNAL][SPTESO]["mpte"]})
    st.factors = (tuple(zeta3_factors), tuple(k4_factors))
    plan, cols = _runs(base, tuple(z0 * f for f in zeta3_factors), tuple(k0 * f for f in k4_factors), seed)
    keys = [k for k in cols["columns"] if k.startswith("holds:")]
    for i in range(len(plan)):
        tr_i = cols["traces"].get(i)
        if tr_i is None or cols["columns"]["error"][i]:
            continue
        st.scan.append(_judge(base, plan.point(i), tr_i, {k: cols["columns"][k][i] for k in keys}))
    return st


def fixes(st: Study) -> list[dict]:
    """The scan points that are admissible and not flagged under :mod:`.rules`, smallest zeta3 first."""
    return sorted((r for r in st.scan if r["admissible"] and not r["flags"]), key=lambda r: (r["zeta3"], r["k4"]))


def summary(st: Study) -> dict:
    """The numbers the report states (see the template's section on this study)."""
    ok = fixes(st)
    at_paper_k4 = [r for r in st.scan if r["k4"] == st.k4]
    return {"zeta3": st.zeta3, "k4": st.k4, "base": st.base, "n_scan": len(st.scan), "n_fixed": len(ok),
            "first_fix": ok[0] if ok else None,
            "first_fix_paper_k4": next((r for r in sorted(at_paper_k4, key=lambda r: r["zeta3"])
                                        if r["admissible"] and not r["flags"]), None),
            "first_sliding_paper_k4": next((r for r in sorted(at_paper_k4, key=lambda r: r["zeta3"])
                                            if r["admissible"] and "sliding" not in r["flags"]), None),
            "zeta3_factors": (min(st.factors[0]), max(st.factors[0])), "n_zeta3": len(st.factors[0]),
            "k4_factors": st.factors[1]}
