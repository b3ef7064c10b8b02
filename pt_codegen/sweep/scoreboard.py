"""The robustness scoreboard of the deployed loop (issue 18): fixed cases on the batch simulator.

Every case runs the generated step at its sample rate in the C batch simulator of
:mod:`pt_codegen.sweep.csim` (the plant integrated between samples by RK4 sub-steps, the
command held), through the same :func:`pt_codegen.sweep.worker.run_chunk` as a sweep, in this
process (no Dask: a few hundred runs).  The cases:

* ``nominal``: the design's initial state and x0 = [20, 0];
* ``grid27``: the true a0, a1, b0 each x0.8, x1, x1.2, from the design's x0 (the controller keeps
  its model);
* ``scan.<key>.<low|high>``: the true b0 (a0) scaled until the loop alternates or is lost
  (:func:`failed`), the boundary bracketed on a coarse grid, then narrowed to 0.5 %;
* ``noise.<sigma>``: white noise on y, 3 seeds, the TRUE position's error;
* ``delay.*``: the loop applying the command ``applied`` samples late, for code planned for
  ``design.delay`` (planned 1; delay-0 code applied one late; delay-1 code applied at once or two
  late): the simulator's command FIFO is set apart from the generated code;
* ``stage``: the simulated piezo stage (:mod:`pt_codegen.model.stage`), for a design that
  estimates the velocity.

Figures per run: max|e1| after T2 at the samples (``e1``) and inside them (``e1_inner``: the plant
re-integrated from each sample's state under the held command, |x1 - xd| at every sub-step),
flip fraction and TV of u after T2, peak |e1| over the whole run, samples whose step returned a
nonzero status (``bad``).  Targets live in
:mod:`pt_codegen.sweep.scoreboard_targets`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from pt_codegen.analysis.conditions import has_deployed_rows
from pt_codegen.analysis.conditions.margins import margins
from pt_codegen.design.design import Design, specs_for
from pt_codegen.lowering.discretize import build_step
from pt_codegen.model import signals
from pt_codegen.model.plant import plant_rhs
from pt_codegen.model.schemes import estimate, get_scheme
from pt_codegen.sweep.engine import make_context
from pt_codegen.sweep.plan import Axis, Plan
from pt_codegen.sweep.worker import run_chunk

#: A run alternates when more than this fraction of its command increments after T2 flip sign.
FLIP_MAX = 0.01
#: ... and is lost when max|e1| after T2 exceeds this [um] (or it diverged).
LOST_UM = 10.0
#: The scans' relative resolution (hi/lo - 1 of the final bracket).
RESOLUTION = 0.005
#: The scans' search ranges (factors on the model's value) and the second initial state.
SCAN_RANGE = {"plant.b0": (0.1, 10.0), "plant.a0": (0.05, 20.0)}
#: Points per scan curve (the plot of the figures over the whole SCAN_RANGE).
CURVE_POINTS = 48
X0_B = (20.0, 0.0)
#: The factors of the 27-plant grid (a0, a1, b0 each).
GRID_FACTORS = (0.8, 1.0, 1.2)
NOISE = (1e-3, 1e-2, 1e-1)
SEEDS = (0, 1, 2)
#: (case id, delay the code plans for, delay the loop applies)
DELAYS = (("delay.planned1", 1, 1), ("delay.d0_applied1", 0, 1), ("delay.d1_applied0", 1, 0),
          ("delay.d1_applied2", 1, 2))
FIGURES = ("e1", "e1_inner", "flip", "tv", "peak", "bad", "diverged")


@dataclass
class Case:
    """One scoreboard row before its targets: figures (worst over its runs) and what it ran."""

    id: str
    label: str
    figures: dict[str, float]
    runs: list[dict] = field(default_factory=list)  # per run: the point and its figures
    note: str = ""


def _lambdified(design: Design, true: dict[str, float]):
    """x1', x2' of the true plant (numpy, t-dependent disturbance) and the reference xd(t)."""
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    f1, f2 = plant_rhs(x1, x2, u, signals.disturbance(design), true["a0"], true["a1"], true["b0"])
    rhs = sp.lambdify((signals.T, x1, x2, u), [f1, f2], modules="numpy")
    xd = sp.lambdify(signals.T, signals.reference(design), modules="numpy")
    return (lambda t, a, b, c: [np.broadcast_to(v, np.shape(t)) for v in rhs(t, a, b, c)],
            lambda t: np.broadcast_to(xd(t), np.shape(t)))


def inner_max_e1(design: Design, trace: np.ndarray, true: dict[str, float], t2: float, substeps: int = 10) -> float:
    """max |x1 - xd| for t >= T2 at the samples and at every RK4 sub-step between them: each
    sample interval integrated again (all at once, numpy) from its recorded state under the
    held command, with the true plant and the scenario's disturbance."""
    t, x1, x2, u = (trace[:, i] for i in (0, 1, 2, 4))
    idx = np.nonzero(t >= t2 - 1e-12)[0][:-1]
    if idx.size == 0:
        return math.nan
    f, xd = _lambdified(design, true)
    worst = float(np.max(np.abs(x1[idx] - xd(t[idx]))))
    for tj, a, _ in held_intervals(f, t[idx], x1[idx], x2[idx], u[idx], design.Ts / substeps, substeps):
        worst = max(worst, float(np.max(np.abs(a - xd(tj)))))
    return worst


def held_intervals(f, t0: np.ndarray, x1: np.ndarray, x2: np.ndarray, u: np.ndarray, h: float, substeps: int):
    """Yield (t, x1, x2) after each of ``substeps`` classical RK4 sub-steps of length ``h`` from
    (x1, x2) at times t0 under the held commands u (arrays: every interval at once)."""
    a, b = x1.copy(), x2.copy()
    for j in range(substeps):
        tj = t0 + j * h
        k1 = f(tj, a, b, u)
        k2 = f(tj + h / 2, a + h / 2 * k1[0], b + h / 2 * k1[1], u)
        k3 = f(tj + h / 2, a + h / 2 * k2[0], b + h / 2 * k2[1], u)
        k4 = f(tj + h, a + h * k3[0], b + h * k3[1], u)
        a = a + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        b = b + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        yield tj + h, a, b


def run_points(design: Design, axes: list[Axis], applied: int | None = None, seed: int = 0, plant: str = "model",
               inner: bool = False) -> list[dict]:
    """The figures of every grid point of ``axes`` on ``design`` (plant keys change the true
    plant only); ``applied``: the loop's delay when it is not the design's own."""
    plan = Plan(tuple(axes), None, seed)
    ctx = make_context(design, plan, False, None, "none", True, plant)
    if applied is not None:
        ctx = dataclasses.replace(ctx, builds={k: dataclasses.replace(v, delay=applied) for k, v in ctx.builds.items()})
    cols = run_chunk(ctx, 0, len(plan))
    c, traces = cols["columns"], cols["traces"]
    t2 = get_scheme(design.scheme).metric_times(design)[1]
    out = []
    for i in range(len(plan)):
        point = plan.point(i)
        tr = traces.get(i, np.empty((0, 8)))
        e = tr[:, 1] - tr[:, 3]
        true = {k: point.get(f"plant.{k}", design.get(f"plant.{k}")) for k in ("a0", "a1", "b0")}
        figs = {"e1": float(c["max_e1_after_T2"][i]), "flip": float(c["flip_fraction_after_T2"][i]),
                "tv": float(c["tv_u_after_T2"][i]), "peak": float(np.max(np.abs(e))) if e.size else math.nan,
                "diverged": float(bool(c["diverged"][i])), "bad": float(c["bad_status_samples"][i])}
        figs["e1_inner"] = inner_max_e1(design, tr, true, t2, ctx.substeps) if inner and plant == "model" else math.nan
        out.append({"point": point, "figures": figs, "error": c["error"][i]})
    return out


def worst(runs: list[dict]) -> dict[str, float]:
    """The worst of each figure over ``runs`` (a non-finite figure is the worst)."""
    got = {}
    for k in FIGURES:
        vals = [r["figures"][k] for r in runs if not math.isnan(r["figures"][k]) or k != "e1_inner"]
        got[k] = math.inf if any(not math.isfinite(v) for v in vals) else (max(vals) if vals else math.nan)
    return got


def failed(fig: dict[str, float]) -> bool:
    """The loop alternates (flip > FLIP_MAX) or is lost (diverged, max|e1| after T2 > LOST_UM, non-finite)."""
    return bool(fig["diverged"]) or not (fig["flip"] <= FLIP_MAX) or not (fig["e1"] <= LOST_UM)


def _factors_fail(design: Design, key: str, factors: list[float]) -> list[bool]:
    base = design.get(key)
    runs = run_points(design, [Axis(key, tuple(base * f for f in factors))])
    return [failed(r["figures"]) for r in runs]


def scan_boundary(design: Design, key: str, side: str) -> tuple[float, float]:
    """(last factor that holds, first that fails) of the true ``key`` from x1 towards ``side``
    (low/high): the first failure on a coarse geometric grid, then the bracket narrowed (7 points
    per pass) to RESOLUTION.  (end, inf) when nothing in SCAN_RANGE fails."""
    lo_f, hi_f = SCAN_RANGE[key]
    end = hi_f if side == "high" else lo_f
    coarse = list(np.geomspace(1.0, end, 25)[1:])
    fails = _factors_fail(design, key, coarse)
    if not any(fails):
        return end, math.inf
    j = fails.index(True)
    good, bad = (1.0 if j == 0 else coarse[j - 1]), coarse[j]
    while max(good, bad) / min(good, bad) - 1 > RESOLUTION:
        pts = list(np.geomspace(good, bad, 9)[1:-1])
        fl = _factors_fail(design, key, pts)
        k = fl.index(True) if any(fl) else len(pts)
        good, bad = (good if k == 0 else pts[k - 1]), (pts[k] if k < len(pts) else bad)
    return float(good), float(bad)


def failure_mode(design: Design, key: str, factor: float) -> str:
    """How the loop fails at ``factor``: it alternates after T2 (the mode a steady-phase
    linearisation predicts) or it is lost (max|e1| after T2 > LOST_UM or diverged, no alternation:
    on exp, with the command at its limit from the observer's transient on)."""
    fig = run_points(design, [Axis(key, (design.get(key) * factor,))])[0]["figures"]
    if fig["flip"] > FLIP_MAX:
        return f"alternates: flip {fig['flip']:.3g}"
    return f"lost without alternating: max abs e1 after T2 {fig['e1']:.3g} um, flip {fig['flip']:.3g}"


def _x0_axes(x0) -> list[Axis]:
    return [Axis("scenario.x0.1", (float(x0[0]),)), Axis("scenario.x0.2", (float(x0[1]),))]


def nominal_cases(design: Design) -> list[Case]:
    """Both initial states, model plant."""
    out = []
    for name, x0 in (("nominal.x0", tuple(design.get("scenario.x0"))), ("nominal.x20", X0_B)):
        runs = run_points(design, _x0_axes(x0), inner=True)
        out.append(Case(name, f"nominal, x(0) = [{x0[0]:g}, {x0[1]:g}]", worst(runs), runs))
    return out


def grid_case(design: Design) -> Case:
    """The 27 true plants."""
    axes = [Axis(f"plant.{k}", tuple(design.get(f"plant.{k}") * f for f in GRID_FACTORS)) for k in ("a0", "a1", "b0")]
    runs = run_points(design, axes)
    return Case("grid27", "27 plants (a0, a1, b0 x0.8, x1, x1.2)", worst(runs), runs)


def scan_cases(design: Design) -> list[Case]:
    """b0 and a0 scans, each side: figure ``boundary`` (the last factor that holds)."""
    out = []
    for key in ("plant.b0", "plant.a0"):
        base = design.get(key)
        factors = np.geomspace(*SCAN_RANGE[key], CURVE_POINTS)
        curve = run_points(design, [Axis(key, tuple(base * f for f in factors))])
        for r, f in zip(curve, factors):
            r["factor"] = float(f)
        for side in ("low", "high"):
            good, bad = scan_boundary(design, key, side)
            name = key.split(".")[1]
            note = (f"holds at x{good:.4g}, fails at x{bad:.4g} ({failure_mode(design, key, bad)})" if math.isfinite(bad)
                    else f"nothing fails down/up to x{good:g} (the scan's end)")
            out.append(Case(f"scan.{name}.{side}", f"true {name}, {side} side: observed boundary", {"boundary": good,
                            "fails_at": bad}, curve if side == "low" else [], note))
    return out


def _stated(design: Design, sigma: float) -> Design | None:
    """The design built for a stated sensor noise (design.noise_std = sigma), or None where the
    option does not apply (another scheme or law, the velocity estimated, delay 1)."""
    if (design.scheme != "pteso_ptsmc" or design.controller != "implicit" or design.velocity != "measured"
            or design.delay or "design.noise_std" in design.values):
        return None
    return design.with_values(design__noise_std=sigma)


def noise_cases(design: Design) -> list[Case]:
    """Noise on y, 3 seeds each (worst seed): the law built for the stated noise (design.noise_std
    = sigma, where it applies: ``noise.<sigma>``) and the law with none stated
    (``noise.<sigma>.unstated``; the only row where the option does not apply)."""
    out = []
    for sigma in NOISE:
        stated = _stated(design, sigma)
        for d, suffix, what in ((stated, "", f"the law built for it (design.noise_std = {sigma:g})"),
                                (design, ".unstated" if stated else "", "design.noise_std not stated")):
            if d is None:
                continue
            runs = [r for s in SEEDS for r in run_points(d, [Axis("sim.noise_std", (sigma,))], seed=s)]
            out.append(Case(f"noise.{sigma:g}{suffix}", f"noise on y, sigma = {sigma:g} um (worst of {len(SEEDS)} "
                            f"seeds), {what}", worst(runs), runs))
    return out


def delay_cases(design: Design) -> list[Case]:
    """The loop's delay set apart from the code's."""
    out = []
    offered = get_scheme(design.scheme).DELAYS
    for name, planned, applied in DELAYS:
        label = f"code for delay {planned}, command applied {applied} sample(s) late"
        if str(planned) not in offered:
            out.append(Case(name, label, {k: math.nan for k in FIGURES}, [],
                            f"not run: design.delay = {planned} is not offered by {design.scheme} "
                            f"(allowed: {', '.join(offered)})"))
            continue
        d = design.with_values(design__delay=str(planned)) if design.delay != planned else design
        runs = run_points(d, _x0_axes(design.get("scenario.x0")), applied=applied)
        out.append(Case(name, label, worst(runs), runs))
    return out


#: The delay-tolerant law the scoreboard offers: the share of the prediction miss the target
#: cancels (design.miss_gain) below which the predicted late delay margin exceeds one sample.
TOLERANT_MISS_GAIN = 0.25


def offered_delay_case(design: Design) -> list[Case]:
    """The offered delay-tolerant law (design.miss_gain = TOLERANT_MISS_GAIN), its command applied
    one sample later than its code plans (none when the design already uses it)."""
    if (design.controller != "implicit" or "design.miss_gain" not in specs_for(design.scheme)
            or design.values.get("design.miss_gain") == TOLERANT_MISS_GAIN):
        return []
    d = design.with_values(design__miss_gain=TOLERANT_MISS_GAIN)
    runs = run_points(d, _x0_axes(design.get("scenario.x0")), applied=d.delay + 1)
    return [Case("offered.delay_tolerant", f"offered law design.miss_gain = {TOLERANT_MISS_GAIN:g}: code for delay "
                 f"{d.delay}, command applied {d.delay + 1} sample(s) late", worst(runs), runs)]


#: The sensor noise of the offered ramp law's noise rows [um] (the scoreboard's smallest).
RAMP_NOISE = 1e-3


def offered_ramp_cases(design: Design) -> list[Case]:
    """The ramp estimate (the default law's) for a design that sets design.estimate = prior (none
    when the design reads the ramp estimate already, or has no zoh observer): nominal; code for
    delay 1 applied 1 sample late; code for the design's delay applied one sample later; and the
    nominal and the planned delay-1 loops under noise sigma = RAMP_NOISE on y (worst of the seeds;
    no design.noise_std stated, since the filtered position needs delay 0): what the prior
    estimate gives up, case for case."""
    if design.scheme != "pteso_ptsmc" or design.controller != "implicit" or design.discretization != "zoh" or \
            estimate.estimate_is_ramp(design.values):
        return []
    d = design.with_values(design__estimate="ramp")
    d1 = d.with_values(design__delay="1") if d.delay != 1 else d
    x0 = _x0_axes(design.get("scenario.x0"))
    noise = [Axis("sim.noise_std", (RAMP_NOISE,))]
    runs = {"nominal": run_points(d, x0, inner=True), "planned1": run_points(d1, x0, applied=1),
            "late": run_points(d, x0, applied=d.delay + 1),
            "noise": [r for s in SEEDS for r in run_points(d, noise, seed=s)],
            "planned1.noise": [r for s in SEEDS for r in run_points(d1, noise, applied=1, seed=s)]}
    what = {"nominal": f"nominal, delay {d.delay}", "planned1": "code for delay 1, applied 1 sample late",
            "late": f"code for delay {d.delay}, command applied {d.delay + 1} sample(s) late",
            "noise": f"noise on y, sigma = {RAMP_NOISE:g} um (worst of {len(SEEDS)} seeds), delay {d.delay}",
            "planned1.noise": f"code for delay 1, applied 1 sample late, noise on y, sigma = {RAMP_NOISE:g} um "
                              f"(worst of {len(SEEDS)} seeds)"}
    return [Case(f"offered.ramp.{k}", f"offered law design.estimate = ramp: {what[k]}", worst(r), r)
            for k, r in runs.items()]


def stage_case(design: Design) -> Case:
    """The simulated stage (needs an estimated velocity and delay 0)."""
    if design.velocity != "estimated" or design.delay:
        return Case("stage", "simulated stage", {k: math.nan for k in FIGURES}, [],
                    "not run: the stage measures position only (needs design.velocity = \"estimated\", delay 0)")
    runs = run_points(design, _x0_axes(design.get("scenario.x0")), plant="stage")
    return Case("stage", "simulated stage (hysteresis, clipped amplifier, noisy quantized sensor)", worst(runs), runs)


def prediction_cases(design: Design, scans: list[Case]) -> list[Case]:
    """The boundaries predicted from the generated step (:mod:`pt_codegen.analysis.conditions.margins`)
    against the observed ones: ``rel_error`` = |predicted / observed - 1|, observed = the geometric
    middle of the scan's final bracket (nan when either side finds no boundary in its range).
    Only for a scheme whose conditions carry these rows (``has_deployed_rows``: the baselines'
    steps have no steady phase the linearisation can take)."""
    if design.controller != "implicit" or not has_deployed_rows(design.scheme):
        return []
    m = margins(design, build_step(design))
    by = {c.id: c for c in scans}
    out = []
    for key in ("b0", "a0"):
        for i, side in enumerate(("low", "high")):
            pred = getattr(m, key)[i]
            c = by[f"scan.{key}.{side}"]
            obs = math.sqrt(c.figures["boundary"] * c.figures["fails_at"]) if math.isfinite(c.figures["fails_at"]) else math.nan
            pred_f = pred if 0.0 < pred < math.inf else math.nan
            err = abs(pred_f / obs - 1.0) if math.isfinite(obs) and math.isfinite(pred_f) else math.nan
            note = "" if math.isfinite(err) else "no boundary in range on " + (
                "either side" if not (math.isfinite(obs) or math.isfinite(pred_f)) else
                ("the observed side" if not math.isfinite(obs) else "the predicted side"))
            if "lost without alternating" in c.note:
                note = (note + "; " if note else "") + ("the observed loop is lost without alternating, not the "
                                                         "steady-phase alternation rho = 1 predicts")
            out.append(Case(f"prediction.{key}.{side}", f"predicted {key} {side} boundary (rho = 1) vs observed",
                            {"predicted": pred_f, "observed": obs, "rel_error": err}, [], note))
    out.append(Case("prediction.delay", "predicted delay margin of the generated loop [samples]",
                    {"late": m.delay_late, "early": m.delay_early}, [],
                    "late: the command applied this much later than planned brings rho to 1"))
    return out


def scoreboard(design: Design) -> list[Case]:
    """Every case of the scoreboard on ``design``, in order."""
    scans = scan_cases(design)
    return [*nominal_cases(design), grid_case(design), *scans, *prediction_cases(design, scans), *noise_cases(design),
            *delay_cases(design), *offered_delay_case(design), *offered_ramp_cases(design), stage_case(design)]
