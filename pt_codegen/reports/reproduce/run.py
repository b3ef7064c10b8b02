"""Running the reproduction: which runs, with what, and their figures.

The scheme lists are data: a scheme that is not registered (or lacks the preset) is skipped
and named in the report, so the baselines slot in once they are merged.
"""
from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pt_codegen.sim import metrics
from pt_codegen.design.design import Design, load_design, preset_names, specs_for
from pt_codegen.sim.experiment import StageRun, Windows, simulate_on_stage
from pt_codegen.model.schemes import SCHEMES
from pt_codegen.model.signals import SIGNALS
from pt_codegen.sim.simulate import Run, simulate_continuous, simulate_sampled
from pt_codegen.toolchain.steppers import make_stepper
from pt_codegen.reports.reproduce.paper import FTESO, OURS, SPTESO

#: A run's figures are "converged by T" when, after T, |e1| never exceeds this many times the
#: steady level (the max |e1| over the last ``STEADY_SPAN`` seconds of the run).
SETTLE_FACTOR = 2.0
STEADY_SPAN = 0.1

#: A run has diverged when a series is not finite, when |e1| exceeds DIVERGED_E1 um (about 3x
#: the stage's 380 um travel: no physical stage gets there), or when, after T1, |d - d_hat|
#: exceeds DIVERGED_DTILDE times the largest |d| (the observer has left the disturbance).
DIVERGED_E1 = 1e3
DIVERGED_DTILDE = 1e3

#: A run is broken -- its figures measure a failure, not the law, so no verdict may rest on it --
#: when it diverged (above), when its command sat at a command limit for more than
#: LIMIT_FRACTION of the run's samples (the figures then measure the limiter: the report's
#: "at a voltage limit" mark uses the same share), or when it lost the reference: its max |e1|
#: over the judged window (after T2; the experiment's steady window) exceeds max |x_d| there,
#: the error of a stage left at rest at x = 0, i.e. of no control at all.
LIMIT_FRACTION = 0.1

#: The sampled laws each scheme runs with: the toolchain's best (the preset: its best observer
#: discretization and its default, sampled-data controller) and the paper's law as printed (the
#: same observer, the control law evaluated at t_k and held: ``design.controller = "explicit"``).
VARIANTS = {
    "best": "the toolchain's best sampled law (the preset's discretization and controller)",
    "printed": "the paper's control law as printed, evaluated at t_k and held (controller = explicit), same observer",
}

#: Caps of theta(t) (39) and Theta(t) (41) in every continuous-time run, whatever the sampled
#: design's Ts: the functions are unbounded at T1, T2, so an integrator needs a cap.  theta <= 150
#: keeps RK4's phase-1 observer stable at every step h of the step table (theta*|r|max*h <= 2.2 <
#: 2.78 at h = 1e-5, |r|max = 1.48e3 for the section 4.1 phi) and binds only in the last T1/150
#: (67 us before T1 = 0.01); Theta <= 1000 binds only in the last T2/1000.
CONTINUOUS_CAPS = {"observer.theta_max": 150.0, "controller.Theta_max": 1000.0}


@dataclass(frozen=True)
class Config:
    """What to run.  ``Config()`` is the full reproduction; :func:`quick_config` a reduced one."""

    sim_schemes: tuple[str, ...] = (OURS, SPTESO)
    exp_schemes: tuple[str, ...] = (OURS, FTESO, SPTESO)
    sim_presets: tuple[str, ...] = ("sim-a", "sim-b")
    x0s: tuple[tuple[float, float], ...] = ((5.0, 0.0), (20.0, 0.0))
    rates: tuple[str, ...] = ("continuous", "sampled")
    sim_t_end: float | None = None          # None: the preset's scenario.t_end
    continuous_dt: float = 1e-6
    continuous_record_every: int = 1        # maxima over every integration step
    variants: tuple[str, ...] = ("best", "printed")
    step_hs: tuple[float, ...] = (1e-5, 1e-6, 2e-7, 1e-7)   # the continuous step table (sim-a, first x0)
    signals: tuple[str, ...] = ("sine5", "sine20", "composite")
    exp_preset: str = "exp"
    windows: Windows = Windows()
    seed: int = 1
    backend: str = "c"


def quick_config() -> Config:
    """A reduced reproduction: one preset, one initial state, short horizons, one signal."""
    return Config(sim_presets=("sim-a",), x0s=((5.0, 0.0),), sim_t_end=0.15, signals=("sine5",),
                  windows=Windows(t_end=0.3, t_steady=0.1), step_hs=(1e-5, 1e-6))


@dataclass
class SimResult:
    """One section 4.1 run."""

    scheme: str
    preset: str
    x0: tuple[float, float]
    rate: str
    design: Design | None = None
    run: Run | None = None
    metrics: dict = field(default_factory=dict)
    error: str | None = None
    variant: str = "best"      # sampled runs: a key of VARIANTS; continuous runs: "best"
    same_as_best: bool = False  # the variant's design is the best one's (the run is shared)


@dataclass
class ExpResult:
    """One experiment run on the simulated stage."""

    scheme: str
    signal: str
    design: Design | None = None
    run: StageRun | None = None
    metrics: dict = field(default_factory=dict)
    error: str | None = None
    variant: str = "best"
    same_as_best: bool = False


@dataclass
class StepResult:
    """One continuous run of the step table: ``scheme`` at integration step ``h``."""

    scheme: str
    h: float
    metrics: dict = field(default_factory=dict)
    error: str | None = None


@dataclass
class Results:
    config: Config
    sim: list[SimResult] = field(default_factory=list)
    exp: list[ExpResult] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    steps: list[StepResult] = field(default_factory=list)

    def sim_run(self, scheme: str, preset: str, x0, rate: str, variant: str = "best") -> SimResult | None:
        for r in self.sim:
            if (r.scheme, r.preset, tuple(r.x0), r.rate, r.variant) == (scheme, preset, tuple(x0), rate, variant):
                return r
        return None

    def exp_run(self, scheme: str, signal: str, variant: str = "best") -> ExpResult | None:
        for r in self.exp:
            if (r.scheme, r.signal, r.variant) == (scheme, signal, variant):
                return r
        return None

    def step_run(self, scheme: str, h: float) -> StepResult | None:
        for r in self.steps:
            if (r.scheme, r.h) == (scheme, h):
                return r
        return None

    @property
    def failures(self) -> list[str]:
        out = [f"{r.scheme} {r.preset} x0={list(r.x0)} {r.rate} {r.variant}: {r.error}" for r in self.sim if r.error]
        out += [f"{r.scheme} {r.signal} {r.variant}: {r.error}" for r in self.exp if r.error]
        return out + [f"{r.scheme} continuous h={r.h:g}: {r.error}" for r in self.steps if r.error]


def available(scheme: str, preset: str) -> str | None:
    """None when ``scheme`` has ``preset``, else why not."""
    if scheme not in SCHEMES:
        return f"scheme {scheme!r} is not in this build (registered: {', '.join(sorted(SCHEMES))})"
    if preset not in preset_names(scheme):
        return f"scheme {scheme!r} has no preset {preset!r}"
    return None


def settling(t: np.ndarray, e: np.ndarray, span: float = STEADY_SPAN, factor: float = SETTLE_FACTOR) -> dict[str, float]:
    """Steady level (max |e| over the last ``span`` s) and the settling time: the last time
    |e| exceeds ``factor`` times that level."""
    t = np.asarray(t)
    level = metrics.mpte(t, e, t[-1] - span, None)
    return {"steady_level": level, "settle_time": metrics.last_exit_time(t, e, factor * level)}


def diverged(t, x1, xd, u, d, dhat, t_obs: float) -> bool:
    """The divergence rule above (``t_obs``: from when d_hat is judged, T1)."""
    series = (x1, u, dhat)
    if not all(np.all(np.isfinite(s)) for s in series):
        return True
    if metrics.peak(np.asarray(x1) - np.asarray(xd)) > DIVERGED_E1:
        return True
    dmax = metrics.peak(d)
    return bool(metrics.mpte(t, np.asarray(d) - np.asarray(dhat), t_obs, None) > DIVERGED_DTILDE * max(dmax, 1.0))


def limit_fraction(u, limits: tuple[float, float] | None) -> float:
    """Share of the samples whose command sits at a command limit (0 without limits)."""
    if limits is None:
        return 0.0
    u = np.asarray(u)
    lo, hi = limits
    return float(np.mean((u <= lo) | (u >= hi)))


def broken(m: dict, t, e1, xd, t_from: float) -> str:
    """Why a run is broken (the rule above), "" when it is not.  ``m`` holds ``diverged`` and
    ``limit_fraction``; ``t_from`` starts the judged window of |e1|."""
    why = []
    if m["diverged"]:
        why.append("diverged")
    if m["limit_fraction"] > LIMIT_FRACTION:
        why.append(f"u at a command limit in {100 * m['limit_fraction']:.0f} % of the samples")
    err, ref = metrics.mpte(t, e1, t_from, None), metrics.mpte(t, xd, t_from, None)
    if not (err <= ref):
        why.append(f"lost the reference, max abs(e1) {err:.3g} um > max abs(x_d) {ref:.3g} um")
    return "; ".join(why)


def broken_reason(r) -> str:
    """Why the run ``r`` (any result with ``metrics``) is broken, "" when it is not or has no
    figures; a diverged run is broken whatever else its metrics say."""
    if r is None or not r.metrics:
        return ""
    why = r.metrics.get("broken", "")
    if r.metrics.get("diverged") and "diverged" not in why:
        why = "diverged" + ("; " + why if why else "")
    return why


def sim_metrics(run: Run, design: Design) -> dict[str, float]:
    """Section 4.1 figures: run.metrics plus settling, chattering and the windowed u figures."""
    T1, T2 = design.param("T1"), design.param("T2")
    m = dict(run.metrics)
    m.update(settling(run.t, run.e1))
    m["T1"], m["T2"] = T1, T2
    m["peak_abs_dtilde_before_T1"] = metrics.mpte(run.t, run.d - run.dhat, None, T1)
    m["u_total_variation_after_T2"] = metrics.total_variation_in(run.t, run.u, T2, None)
    m["u_sign_flip_fraction_after_T2"] = metrics.sign_flip_fraction(run.u[metrics.window_mask(run.t, T2, None)])
    m["finite"] = bool(np.all(np.isfinite(run.x1)) and np.all(np.isfinite(run.u)))
    m["diverged"] = diverged(run.t, run.x1, run.xd, run.u, run.d, run.dhat, T1)
    m["limit_fraction"] = limit_fraction(run.u, design.limits)
    m["broken"] = broken(m, run.t, run.e1, run.xd, T2)
    return m


def exp_metrics(run: StageRun, design: Design, windows: Windows = Windows()) -> dict[str, float]:
    """Experiment figures: run.metrics plus settling of the measured error, divergence (d_hat
    judged after T1 when the design has one, else over the whole run) and the broken rule
    (|e1| judged over the steady window)."""
    m = dict(run.metrics)
    m.update(settling(run.t, run.e1, span=0.2))
    m["finite"] = bool(np.all(np.isfinite(run.x1)) and np.all(np.isfinite(run.u)))
    try:
        t_obs = design.param("T1")
    except KeyError:
        t_obs = 0.0
    m["diverged"] = diverged(run.t, run.x1, run.xd, run.u, run.d, run.dhat, t_obs)
    m["limit_fraction"] = limit_fraction(run.u, design.limits)
    m["broken"] = broken(m, run.t, run.e1, run.xd, windows.t_steady)
    return m


def _short_error(exc: BaseException) -> str:
    last = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return last if len(last) < 400 else last[:400] + "..."


def plan(cfg: Config) -> tuple[list[tuple], list[tuple], list[str], list[tuple]]:
    """The runs to make: (section 4.1 tasks, experiment tasks, skipped-with-reason, step-table
    tasks).  Variants come best first, so a variant whose design is the best one reuses its run."""
    skipped: list[str] = []
    sim_tasks: list[tuple] = []
    for scheme in cfg.sim_schemes:
        for preset in cfg.sim_presets:
            why = available(scheme, preset)
            if why:
                if f"section 4.1: {why}" not in skipped:
                    skipped.append(f"section 4.1: {why}")
                continue
            for x0 in cfg.x0s:
                for rate in cfg.rates:
                    for variant in (cfg.variants if rate == "sampled" else ("best",)):
                        sim_tasks.append((scheme, preset, tuple(x0), rate, variant))
    exp_tasks: list[tuple] = []
    for scheme in cfg.exp_schemes:
        why = available(scheme, cfg.exp_preset)
        if why:
            skipped.append(f"experiment: {why}")
            continue
        for sig in cfg.signals:
            for variant in cfg.variants:
                exp_tasks.append((scheme, sig, variant))
    step_tasks: list[tuple] = []
    if cfg.x0s and "sim-a" in cfg.sim_presets:
        for scheme in (s for s in (OURS, SPTESO) if s in cfg.sim_schemes and not available(s, "sim-a")):
            step_tasks += [(scheme, h) for h in cfg.step_hs]
    return sim_tasks, exp_tasks, skipped, step_tasks


def design_for(scheme: str, preset: str, rate: str, variant: str) -> tuple[Design, bool]:
    """The design of one run, and whether it is the best variant's design (the run is shared).

    Continuous runs take CONTINUOUS_CAPS (for the keys the scheme has); the printed variant
    takes ``design.controller = "explicit"`` where the preset's controller is another."""
    d = load_design(scheme, preset)
    if rate == "continuous":
        specs = specs_for(scheme)
        over = {k.replace(".", "__"): v for k, v in CONTINUOUS_CAPS.items() if k in specs}
        return (d.with_values(**over) if over else d), False
    if variant == "printed":
        if d.controller == "explicit":
            return d, True
        return d.with_values(design__controller="explicit", design__name=d.name + "_printed"), False
    if variant != "best":
        raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")
    return d, False


def _sim_task(cfg: Config, task: tuple, done: dict) -> SimResult:
    scheme, preset, x0, rate, variant = task
    r = SimResult(scheme, preset, x0, rate, variant=variant)
    try:
        d, shared = design_for(scheme, preset, rate, variant)
        r.design, r.same_as_best = d, shared
        best = done.get((scheme, preset, x0, rate))
        if shared and best is not None:
            r.run, r.metrics, r.error = best.run, best.metrics, best.error
            return r
        if rate == "continuous":
            r.run = simulate_continuous(d, x0, dt=cfg.continuous_dt, t_end=cfg.sim_t_end, record_every=cfg.continuous_record_every)
        else:
            r.run = simulate_sampled(d, x0, backend=cfg.backend, t_end=cfg.sim_t_end)
        r.metrics = sim_metrics(r.run, d)
    except Exception as exc:  # a failing run is reported, the others still run
        r.error = _short_error(exc)
    if variant == "best":
        done[(scheme, preset, x0, rate)] = r
    return r


def _exp_task(cfg: Config, task: tuple, done: dict) -> ExpResult:
    scheme, sig, variant = task
    r = ExpResult(scheme, sig, variant=variant)
    try:
        d, shared = design_for(scheme, cfg.exp_preset, "sampled", variant)
        r.design, r.same_as_best = d, shared
        best = done.get((scheme, sig))
        if shared and best is not None:
            r.run, r.metrics, r.error = best.run, best.metrics, best.error
            return r
        key = ("stepper", d.name)
        if key not in done:  # one compiled step per design, reset by every run
            done[key] = make_stepper(d, cfg.backend)
        r.run = simulate_on_stage(d, SIGNALS[sig], cfg.windows, seed=cfg.seed, stepper=done[key])
        r.metrics = exp_metrics(r.run, d, cfg.windows)
    except Exception as exc:
        r.error = _short_error(exc)
    if variant == "best":
        done[(scheme, sig)] = r
    return r


#: The step table's figures (a run's full metrics stay in the section 4.1 table).
STEP_KEYS = ("max_abs_dtilde_after_T1", "max_abs_e1_after_T2", "diverged", "broken")


def _step_task(cfg: Config, task: tuple, res: Results) -> StepResult:
    scheme, h = task
    r = StepResult(scheme, h)
    x0 = tuple(cfg.x0s[0])
    try:
        same = res.sim_run(scheme, "sim-a", x0, "continuous") if h == cfg.continuous_dt else None
        if same is not None and same.metrics:
            m = same.metrics
        else:
            d, _ = design_for(scheme, "sim-a", "continuous", "best")
            m = sim_metrics(simulate_continuous(d, x0, dt=h, t_end=cfg.sim_t_end, record_every=1,
                                                max_records=int(round((cfg.sim_t_end or d.get("scenario.t_end")) / h))), d)
        r.metrics = {k: m[k] for k in STEP_KEYS}
    except Exception as exc:
        r.error = _short_error(exc)
    return r


def run_all(cfg: Config = Config(), progress: bool = True, on_task: Callable[[str], None] | None = None) -> Results:
    """Make every run of ``cfg`` (tqdm progress on stderr when ``progress``)."""
    from tqdm import tqdm

    sim_tasks, exp_tasks, skipped, step_tasks = plan(cfg)
    res = Results(cfg, skipped=skipped)
    tasks = [("sim", t) for t in sim_tasks] + [("exp", t) for t in exp_tasks] + [("step", t) for t in step_tasks]
    bar = tqdm(tasks, desc="reproduce", unit="run", disable=not progress, dynamic_ncols=True)
    done: dict = {}
    for kind, task in bar:
        bar.set_postfix_str(" ".join(str(x) for x in task), refresh=False)
        if on_task:
            on_task(" ".join(str(x) for x in task))
        if kind == "sim":
            res.sim.append(_sim_task(cfg, task, done))
        elif kind == "exp":
            res.exp.append(_exp_task(cfg, task, done))
        else:
            res.steps.append(_step_task(cfg, task, res))
    return res
