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
from pt_codegen.model.schemes import get_scheme
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.laws import choose
from pt_codegen.reports.reproduce.rate_study import study
from pt_codegen.reports.reproduce.tuned import check as check_tuned
from pt_codegen.reports.reproduce.tuned import load_tuned
from pt_codegen.reports.reproduce.paper import FTESO, OURS, SPTESO

#: The sampled laws each scheme runs with.  ``fixed``: the law fixed before the runs by the
#: robustness scoreboard on the nominal model (:mod:`.laws`), with the paper's Table 1 gains;
#: ``printed``: the paper's control law as printed, evaluated at t_k and held (controller =
#: explicit), same observer; ``tuned`` (experiment only, with ``Config.tuned_dir``): the fixed
#: law with every scheme's gains read from ``<tuned_dir>/<scheme>_<preset>.toml``.
VARIANTS = {
    "fixed": "the law fixed before the runs by the robustness scoreboard on the nominal model, Table 1 gains",
    "printed": "the paper's control law as printed, evaluated at t_k and held (controller = explicit), same observer",
    "tuned": "the fixed law with the gains of the tuned design files",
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
    variants: tuple[str, ...] = ("fixed", "printed")
    tuned_dir: str | None = None            # the tuned design files (<scheme>_<exp_preset>.toml); None: not run
    rate_study: bool = True                 # the SPTESO-PTNSMC 20 Hz study (needs sine20 among the signals)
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
    variant: str = "fixed"     # sampled runs: a key of VARIANTS; continuous runs: "fixed"
    same_as_best: bool = False  # the variant's design is the fixed law's (the run is shared)


@dataclass
class ExpResult:
    """One experiment run on the simulated stage."""

    scheme: str
    signal: str
    design: Design | None = None
    run: StageRun | None = None
    metrics: dict = field(default_factory=dict)
    error: str | None = None
    variant: str = "fixed"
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
    laws: dict = field(default_factory=dict)  # (scheme, preset) -> laws.LawChoice, fixed before the runs
    rate_study: object | None = None  # rate_study.Study of the SPTESO-PTNSMC 20 Hz run (None: not run)

    def sim_run(self, scheme: str, preset: str, x0, rate: str, variant: str = "fixed") -> SimResult | None:
        for r in self.sim:
            if (r.scheme, r.preset, tuple(r.x0), r.rate, r.variant) == (scheme, preset, tuple(x0), rate, variant):
                return r
        return None

    def exp_run(self, scheme: str, signal: str, variant: str = "fixed") -> ExpResult | None:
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


def flag_reason(r, ignore: tuple[str, ...] = ()) -> str:
    """Why the run ``r`` (any result with ``metrics``) is flagged under :mod:`.rules` (its flag
    kinds not in ``ignore``), "" when it is not or has no figures."""
    if r is None or not r.metrics:
        return ""
    return rules.reason(r.metrics, ignore)


def sim_metrics(run: Run, design: Design) -> dict[str, float]:
    """Section 4.1 figures: run.metrics plus the windowed u figures and the rules' figures and
    flags (:func:`.rules.judge`, judged from T2)."""
    T1, T2 = design.param("T1"), design.param("T2")
    m = dict(run.metrics)
    m["T1"], m["T2"] = T1, T2
    m["peak_abs_dtilde_before_T1"] = metrics.mpte(run.t, run.d - run.dhat, None, T1)
    m["u_total_variation_after_T2"] = metrics.total_variation_in(run.t, run.u, T2, None)
    m["u_sign_flip_fraction_after_T2"] = metrics.sign_flip_fraction(run.u[metrics.window_mask(run.t, T2, None)])
    m["finite"] = bool(np.all(np.isfinite(run.x1)) and np.all(np.isfinite(run.u)))
    m.update(rules.judge(design.scheme, design, run.t, run.e1, run.xd, run.u, run.d, run.dhat, run.x1, T1, T2))
    return m


def exp_metrics(run: StageRun, design: Design, windows: Windows = Windows()) -> dict[str, float]:
    """Experiment figures: run.metrics plus the rules' figures and flags on the measured error
    (:func:`.rules.judge`, judged from the scheme's ``metric_times``: T2, or FTESO-CSMC's t_ctrl)."""
    m = dict(run.metrics)
    m["finite"] = bool(np.all(np.isfinite(run.x1)) and np.all(np.isfinite(run.u)))
    t_obs, t_from = get_scheme(design.scheme).metric_times(design)
    m.update(rules.judge(design.scheme, design, run.t, run.e1, run.xd, run.u, run.d, run.dhat, run.x1, t_obs, t_from))
    return m


def _short_error(exc: BaseException) -> str:
    last = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return last if len(last) < 400 else last[:400] + "..."


def exp_variants(cfg: Config) -> tuple[str, ...]:
    """The experiment's variants: the config's, and ``tuned`` when tuned files are given."""
    return tuple(cfg.variants) + (("tuned",) if cfg.tuned_dir and "tuned" not in cfg.variants else ())


def plan(cfg: Config) -> tuple[list[tuple], list[tuple], list[str], list[tuple]]:
    """The runs to make: (section 4.1 tasks, experiment tasks, skipped-with-reason, step-table
    tasks).  Variants come fixed law first, so a variant whose design is that one reuses its run."""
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
                    for variant in (cfg.variants if rate == "sampled" else ("fixed",)):
                        sim_tasks.append((scheme, preset, tuple(x0), rate, variant))
    exp_tasks: list[tuple] = []
    for scheme in cfg.exp_schemes:
        why = available(scheme, cfg.exp_preset)
        if why:
            skipped.append(f"experiment: {why}")
            continue
        for sig in cfg.signals:
            for variant in exp_variants(cfg):
                exp_tasks.append((scheme, sig, variant))
    step_tasks: list[tuple] = []
    if cfg.x0s and "sim-a" in cfg.sim_presets:
        for scheme in (s for s in (OURS, SPTESO) if s in cfg.sim_schemes and not available(s, "sim-a")):
            step_tasks += [(scheme, h) for h in cfg.step_hs]
    return sim_tasks, exp_tasks, skipped, step_tasks


def _law_name(d: Design, over: dict) -> str:
    """The design name of a law (the preset's name when the law is the preset's own)."""
    if all(d.values.get(k.replace("__", ".")) == v for k, v in over.items()):
        return d.name
    return "_".join([d.name] + [str(v) for v in over.values()])


def design_for(scheme: str, preset: str, rate: str, variant: str, laws: dict | None = None,
               tuned_dir: str | None = None) -> tuple[Design, bool]:
    """The design of one run, and whether it is the fixed law's design (the run is shared).

    Continuous runs take CONTINUOUS_CAPS (for the keys the scheme has); ``fixed`` takes the law
    of ``laws[(scheme, preset)]`` (:class:`.laws.LawChoice`; the preset's law without one); the
    printed variant ``design.controller = "explicit"``; ``tuned`` the tuned file (:mod:`.tuned`)."""
    d = load_design(scheme, preset)
    if rate == "continuous":
        specs = specs_for(scheme)
        over = {k.replace(".", "__"): v for k, v in CONTINUOUS_CAPS.items() if k in specs}
        return (d.with_values(**over) if over else d), False
    law = laws[(scheme, preset)].overrides if laws and (scheme, preset) in laws else {}
    fixed = d.with_values(design__name=_law_name(d, law), **law) if law else d
    if variant == "fixed":
        return fixed, False
    if variant == "printed":
        if fixed.controller == "explicit":
            return fixed, True
        return d.with_values(design__controller="explicit", design__name=d.name + "_printed"), False
    if variant == "tuned" and tuned_dir:
        return load_tuned(tuned_dir, scheme, preset, law), False
    raise ValueError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")


def _sim_task(cfg: Config, task: tuple, done: dict, laws: dict) -> SimResult:
    scheme, preset, x0, rate, variant = task
    r = SimResult(scheme, preset, x0, rate, variant=variant)
    try:
        d, shared = design_for(scheme, preset, rate, variant, laws)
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
    if variant == "fixed":
        done[(scheme, preset, x0, rate)] = r
    return r


def _exp_task(cfg: Config, task: tuple, done: dict, laws: dict) -> ExpResult:
    scheme, sig, variant = task
    r = ExpResult(scheme, sig, variant=variant)
    try:
        d, shared = design_for(scheme, cfg.exp_preset, "sampled", variant, laws, cfg.tuned_dir)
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
    if variant == "fixed":
        done[(scheme, sig)] = r
    return r


#: The step table's figures (a run's full metrics stay in the section 4.1 table).
STEP_KEYS = ("max_abs_dtilde_after_T1", "max_abs_e1_after_T2", "diverged", "flags", "flagged")


def _step_task(cfg: Config, task: tuple, res: Results) -> StepResult:
    scheme, h = task
    r = StepResult(scheme, h)
    x0 = tuple(cfg.x0s[0])
    try:
        same = res.sim_run(scheme, "sim-a", x0, "continuous") if h == cfg.continuous_dt else None
        if same is not None and same.metrics:
            m = same.metrics
        else:
            d, _ = design_for(scheme, "sim-a", "continuous", "fixed")
            m = sim_metrics(simulate_continuous(d, x0, dt=h, t_end=cfg.sim_t_end, record_every=1,
                                                max_records=int(round((cfg.sim_t_end or d.get("scenario.t_end")) / h))), d)
        r.metrics = {k: m[k] for k in STEP_KEYS}
    except Exception as exc:
        r.error = _short_error(exc)
    return r


def fix_laws(cfg: Config) -> dict:
    """Each (scheme, preset)'s sampled law, fixed before any run (:func:`.laws.choose`)."""
    pairs = [(s, p) for s in cfg.sim_schemes for p in cfg.sim_presets if "sampled" in cfg.rates]
    pairs += [(s, cfg.exp_preset) for s in cfg.exp_schemes if cfg.signals]
    return {pair: choose(*pair) for pair in dict.fromkeys(pairs) if not available(*pair)}


def run_all(cfg: Config = Config(), progress: bool = True, on_task: Callable[[str], None] | None = None) -> Results:
    """Fix every law, then make every run of ``cfg`` (tqdm progress on stderr when ``progress``)."""
    from tqdm import tqdm

    if cfg.tuned_dir:
        check_tuned(cfg.tuned_dir, tuple(s for s in cfg.exp_schemes if not available(s, cfg.exp_preset)), cfg.exp_preset)
    sim_tasks, exp_tasks, skipped, step_tasks = plan(cfg)
    res = Results(cfg, skipped=skipped, laws=fix_laws(cfg))
    tasks = [("sim", t) for t in sim_tasks] + [("exp", t) for t in exp_tasks] + [("step", t) for t in step_tasks]
    bar = tqdm(tasks, desc="reproduce", unit="run", disable=not progress, dynamic_ncols=True)
    done: dict = {}
    for kind, task in bar:
        bar.set_postfix_str(" ".join(str(x) for x in task), refresh=False)
        if on_task:
            on_task(" ".join(str(x) for x in task))
        if kind == "sim":
            res.sim.append(_sim_task(cfg, task, done, res.laws))
        elif kind == "exp":
            res.exp.append(_exp_task(cfg, task, done, res.laws))
        else:
            res.steps.append(_step_task(cfg, task, res))
    if cfg.rate_study and SPTESO in cfg.exp_schemes and "sine20" in cfg.signals and not available(SPTESO, cfg.exp_preset):
        design, _ = design_for(SPTESO, cfg.exp_preset, "sampled", "fixed", res.laws)
        res.rate_study = study(design, cfg.windows.t_end, cfg.seed)
    return res
