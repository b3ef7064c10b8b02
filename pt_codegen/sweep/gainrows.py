"""The gain-dependent rows of the conditions report, evaluated per run of a sweep (issue 23, item 5).

In ``closed`` mode (what ``auto`` picks for a Monte Carlo over gains) a run's verdicts come from
relations between design numbers (:class:`pt_codegen.sweep.outcome.Verdicts`).  The rows below
are numerical evaluations instead; each is computed here for the run's own controller design
by the very code the report uses, on **the step the run runs**: the build's generated step
(:func:`pt_codegen.lowering.discretize.build_step` of the build's design, its folded numbers,
such as the implicit law's Newton step count, those of the build) with the run's run-time
parameters (gains, times) in place of the build's:

* ``controller.k2_design``: k2 above the derived bound on |dtilde| after T2 (the report's
  ``_k2_design_row``; the observer analysis it needs is shared by every run with the same
  non-controller values);
* ``sampled.implicit.newton``: the build's Newton step count meets NEWTON_RTOL at the run's gains
  and h range (``sampled_law.newton_error``; the report asks for the smallest count at the design's
  own gains, which is the build's count for the build's gains);
* ``sampled.implicit.closed_loop.b0x0.8`` / ``b0x1.2``: the spectral radius of the step's sampled
  closed loop with the true b0 at each end of the band (``closed_loop_map``);
* ``sampled.closed_loop.<discretization>.tanh1`` / ``tanh0``: the same loop with the model's b0,
  the tanh at its slope at s = 0 and saturated (either law);
* ``sampled.generated.true_plant``: the loop as deployed (:mod:`pt_codegen.analysis.conditions.margins`:
  the linearised step, the exact ZOH of the true plant, the planned delay) with the run's own
  true a0 and b0 (a1 the model's, as margins.py takes it) has spectral radius below 1: the run
  lies inside the a0/b0 boundaries margins.py predicts.

They cost 0.5 to 0.8 s of a worker per distinct controller design (the Newton grid is most of it;
every result is cached by its inputs), so they are evaluated per run up to
:data:`MAX_DESIGNS` distinct controller designs; beyond, the summary says so, row by row.
Only the designs of pteso_ptsmc (the report of :mod:`pt_codegen.analysis.conditions.pteso_ptsmc`)
have them; the implicit-law rows apply to a design with ``design.controller = "implicit"``.
"""
from __future__ import annotations


import sympy as sp

from pt_codegen.analysis.conditions import pteso_ptsmc as report
from pt_codegen.analysis.conditions.eso_error import analyse_observer, scenario_d0
from pt_codegen.analysis.conditions.implicit import GAIN_BAND, gamma_min
from pt_codegen.analysis.conditions.margins import radius, step_linearization
from pt_codegen.analysis.conditions.model import HOLDS, UNCHECKED, Condition
from pt_codegen.analysis.conditions.ptsmc import sliding_derivation
from pt_codegen.analysis.conditions.sampled import closed_loop_map
from pt_codegen.design.design import Design
from pt_codegen.model.schemes import get_scheme, sampled_law
from pt_codegen.model.schemes.protocol import option

K2 = "controller.k2_design"
NEWTON = "sampled.implicit.newton"
CLOSED_LOOP = tuple(f"sampled.implicit.closed_loop.b0x{g:g}" for g in GAIN_BAND)
TRUE_PLANT = "sampled.generated.true_plant"
def margin_rows_why(evaluated: bool) -> dict[str, str]:
    """The report's deployed-loop rows (margins.py, information rows of the full report) and why
    a sweep does not evaluate them per run as they stand; ``evaluated``: whether the true-plant
    row is evaluated per run."""
    interval = (f"evaluated per run as {TRUE_PLANT}: the run's own true a0 and b0 against the same boundary"
                if evaluated else "no run is placed against it here: the true-plant row is evaluated only when the "
                "true a0 or b0 is swept (as a list or a range), within the design limit")
    return {"sampled.generated.b0_interval": interval, "sampled.generated.a0_interval": interval,
            "sampled.generated.delay_margin": "the loop's tolerance of a command applied later than design.delay "
            "plans: no run of a sweep applies it late (the robustness scoreboard runs those cases: pt-codegen "
            "robustness)"}


#: The tanh slopes of the sampled closed loop's rows (``sampled.closed_loop.<method>.tanh<w>``).
SLOPES = (1, 0)
#: Per-run evaluation up to this many distinct controller designs (0.5 to 0.8 s of a worker each).
MAX_DESIGNS = 256
#: The condition set these rows belong to.
REPORT = report.__name__


def applies(design: Design) -> tuple[str, ...]:
    """The rows evaluated per run that ``design``'s report has (its condition set, its law), in
    report order (the true-plant row last)."""
    if option(get_scheme(design.scheme), "CONDITIONS") != REPORT:
        return ()
    implicit = design.controller == "implicit"
    loop = tuple(_loop_key(design, w) for w in SLOPES)
    return (K2, NEWTON, *CLOSED_LOOP, *loop, TRUE_PLANT) if implicit else (K2, *loop)


def _loop_key(design: Design, slope: int) -> str:
    return f"sampled.closed_loop.{design.discretization}.tanh{slope}"


def true_plant_row(design: Design) -> Condition:
    """The report-style row of :data:`TRUE_PLANT` (its title and form, for the summary)."""
    return Condition(
        TRUE_PLANT, "Sampled data at the design's Ts", "the run's true a0, b0 inside the boundaries predicted from the "
        "generated step (rho of the deployed loop < 1)", "pt_codegen.analysis.conditions.margins", "condition",
        sp.StrictLessThan(sp.Symbol("rho_true"), 1, evaluate=False), (), HOLDS, gating=False,
        note="a1 the model's; rho from margins.radius at the run's a0 and b0 factors")


def _h_range(design: Design) -> tuple[float, float]:
    """h = Ts*Gamma2 over the phases, as the report's implicit rows take it."""
    scheme = get_scheme(design.scheme)
    g2max = float(sliding_derivation(scheme).G2max.subs(scheme.symbols().mu2, design.param("mu2")))
    return design.Ts * gamma_min(design), design.Ts * g2max


def _gains(design: Design) -> dict:
    P = get_scheme(design.scheme).symbols()
    return {getattr(P, k): design.param(k) for k in ("k0", "k1", "k2")}


class GainRows:
    """The rows of :func:`applies` per run; ``builds``: build key -> the build's design; ``rows``:
    the rows to evaluate (``all`` mode takes only the true-plant row)."""

    def __init__(self, builds: dict[tuple, Design], rows: frozenset[str] | None = None) -> None:
        self.builds = builds
        #: the rows evaluated (default: every row that applies)
        self.rows = rows if rows is not None else frozenset(k for d in builds.values() for k in applies(d))
        self._cache: dict = {}

    def __getstate__(self) -> dict:  # shipped to the workers without what they compute
        return {"builds": self.builds, "rows": self.rows}

    def __setstate__(self, state: dict) -> None:
        self.builds, self.rows = state["builds"], state["rows"]
        self._cache = {}

    def _memo(self, key: tuple, make):
        if key not in self._cache:
            if len(self._cache) > 20000:
                self._cache.clear()
            self._cache[key] = make()
        return self._cache[key]

    def step(self, build: tuple, design: Design):
        """The step the run runs: the build's step with the run's run-time parameters."""
        from pt_codegen.lowering.discretize import build_step, with_run_time_values  # noqa: PLC0415 (a build: only when needed)

        prog = self._memo(("prog", build), lambda: build_step(self.builds[build]))
        return with_run_time_values(prog, design)

    def _k2(self, design: Design) -> bool | None:
        key = ("an", design.scheme, design.velocity,
               tuple(sorted((k, repr(v)) for k, v in design.values.items() if not k.startswith("controller."))))
        an = self._memo(key, lambda: analyse_observer(report.scheme, report._params(design), design.velocity,
                                                      scenario_d0(design)))
        status = report._k2_design_row(design, an, design.velocity == "estimated").status
        return None if status == UNCHECKED else status == HOLDS

    def _newton(self, build: tuple, design: Design) -> bool:
        res = sampled_law.backward_euler_residual(get_scheme(design.scheme))
        b = self.builds[build]
        n, _ = sampled_law.newton_iterations(res, _gains(b), _h_range(b))
        return sampled_law.newton_error(res, _gains(design), _h_range(design), n) <= sampled_law.NEWTON_RTOL

    def __call__(self, design: Design, build: tuple, factors: tuple[float, float]) -> dict[str, bool | None]:
        """The verdicts of the rows that apply to the run (controller design ``design`` on the
        build ``build``, true a0 and b0 at ``factors`` times the model's)."""
        key = (build, tuple(sorted((k, repr(v)) for k, v in design.values.items())))
        prog = lambda: self.step(build, design)  # noqa: E731
        make = {K2: lambda: self._k2(design), NEWTON: lambda: self._newton(build, design)}
        for name, gain in zip(CLOSED_LOOP, GAIN_BAND):
            make[name] = lambda g=gain: closed_loop_map(
                design, design.discretization, 1, prog(), plant_gain=g).spectral_radius < 1
        for w in SLOPES:
            make[_loop_key(design, w)] = lambda w=w: closed_loop_map(
                design, design.discretization, w, prog()).spectral_radius < 1

        def true_plant() -> bool:
            lin = self._memo(("lin",) + key, lambda: step_linearization(design, prog()))
            return radius(lin, a0_factor=factors[0], b0_factor=factors[1]) < 1

        make[TRUE_PLANT] = true_plant
        return {name: self._memo((name, factors if name == TRUE_PLANT else None) + key, make[name])
                for name in applies(self.builds[build]) if name in self.rows}
