"""The default estimate (design.estimate = ramp, design.ramp_gain by the velocity source) and the
scoreboard criteria it was picked by (pt_codegen/model/schemes/estimate.py): each criterion is
run here on the default and on the next larger gain of the scan, which must fail it, so the
default is where the criteria put it and the check can fail."""
from __future__ import annotations

import sympy as sp

from conftest import require_compiler
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.model.schemes import estimate
from pt_codegen.sweep import scoreboard as sb


def test_default_rule():
    """ramp with the zoh observer and the implicit law, prior otherwise; the gain by velocity."""
    assert estimate.default_estimate({"design.discretization": "zoh", "design.controller": "implicit"}) == "ramp"
    assert estimate.default_estimate({"design.discretization": "rk4"}) == "prior"
    assert estimate.default_estimate({"design.controller": "explicit"}) == "prior"
    assert estimate.ramp_gain({"design.velocity": "measured"}) == sp.Rational(1, 50)
    assert estimate.ramp_gain({"design.velocity": "estimated"}) == sp.Rational(1, 10)
    assert estimate.ramp_gain({"design.velocity": "estimated", "design.ramp_gain": 1}) == 1


def test_innovation_filter_state_only_when_filtered():
    """The filter keeps its state (innov_f, initialised to 0) only for a gain below 1; the
    unfiltered correction and the prior estimate have none."""
    d = load_design("pteso_ptsmc", "sim-a")
    names = lambda design: {f.name for f in build_step(design).state}  # noqa: E731
    assert "innov_f" in names(d) and build_step(d).state_init["innov_f"] == 0
    assert "innov_f" not in names(d.with_values(design__ramp_gain=1))
    assert "innov_f" not in names(d.with_values(design__estimate="prior"))


def _late(design) -> float:
    """max|e1| after T2 [um], delay-0 code with its command applied one sample late."""
    return sb.worst(sb.run_points(design, sb._x0_axes(design.get("scenario.x0")), applied=1))["e1"]


def test_measured_velocity_gain_is_the_largest_that_stays_bounded_late():
    """Criterion (a) on sim-a: with the default 1/50 the late command chatters but stays bounded
    (max|e1| after T2 <= 10 um); the next gain of the scan, 1/20, runs away."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    assert _late(d) <= 10.0
    assert _late(d.with_values(design__ramp_gain=0.05)) > 10.0


def _noisy(design, sigma: float = 1e-2) -> float:
    runs = [r for s in sb.SEEDS for r in sb.run_points(design, [sb.Axis("sim.noise_std", (sigma,))], seed=s)]
    return sb.worst(runs)["e1"]


def test_estimated_velocity_gain_is_the_largest_no_worse_than_prior_under_noise():
    """Criterion (b) on exp: under noise sigma = 1e-2 um on y the default 1/10 is no worse than
    the prior estimate; the next gain of the scan, 1/5, is worse."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "exp")
    prior = _noisy(d.with_values(design__estimate="prior"))
    assert _noisy(d) <= prior
    assert _noisy(d.with_values(design__ramp_gain=0.2)) > prior


def test_offered_ramp_rows_run_only_for_a_prior_design():
    """The scoreboard's offered.ramp.* rows: none for the default law (it reads the ramp
    estimate already), the ramp law's figures beside a design that sets the prior estimate."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    assert sb.offered_ramp_cases(d) == []
    rows = {c.id: c for c in sb.offered_ramp_cases(d.with_values(design__estimate="prior"))}
    assert set(rows) == {f"offered.ramp.{k}" for k in ("nominal", "planned1", "late", "noise", "planned1.noise")}
    assert rows["offered.ramp.nominal"].figures["e1"] < 5e-5
