"""Each scheme's sampled law, fixed before its runs (issue 21, item 3).

The candidates are the laws a scheme offers: every ``design.controller`` it supports and, for
the implicit law of a scheme with ``design.dtilde``, each of its d~ options.  Each candidate runs
on the robustness scoreboard's cases on the **nominal model** (:mod:`pt_codegen.sweep.scoreboard`:
the generated step at Ts on the batch simulator, the plant (2) integrated between samples, the
command held), never on the stage and never per signal:

* ``nominal.x0`` and ``nominal.x20``: the preset's initial state and x(0) = [20, 0];
* ``noise``: white noise of :data:`NOISE_SIGMA` um on y, the scoreboard's three seeds.

A candidate is admissible when no noise-free run fails the scoreboard's rule
(:func:`pt_codegen.sweep.scoreboard.failed`: alternating command, lost, diverged) and no noisy
run is lost or diverges (noise on y makes every law's command increments change sign, so the
alternation test is not applied to them).  The law is the
admissible candidate with the smallest worst max |e1| after T2 over these runs (the first in
candidate order on a tie; the preset's own law comes first).  The rule is fixed here, before any
run of the reproduction; the report prints every candidate's figures and the choice.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from pt_codegen.design.design import Design, load_design, specs_for
from pt_codegen.model.schemes import get_scheme
from pt_codegen.model.schemes.sampled_law import DTILDE_DEFAULT
from pt_codegen.sweep.plan import Axis
from pt_codegen.sweep.scoreboard import LOST_UM, SEEDS, X0_B, _x0_axes, failed, run_points, worst

#: Noise on y of the selection's noise case [um] (the stage's sensor noise is 0.005 um rms).
NOISE_SIGMA = 1e-2

RULE = ("on the nominal model (the scoreboard's batch simulator, plant (2), command held): runs from the preset's x(0) "
        f"and from x(0) = [{X0_B[0]:g}, {X0_B[1]:g}], and with noise sigma = {NOISE_SIGMA:g} um on y ({len(SEEDS)} seeds); "
        "admissible: no noise-free run alternates (flip fraction after T2 above the scoreboard's 0.01), and no run is lost "
        f"(max abs(e1) after T2 above {LOST_UM:g} um) or diverges; chosen: "
        "the admissible law with the smallest worst max abs(e1) after T2 (ties: the preset's law first)")


@dataclass
class Candidate:
    """One law a scheme offers and its figures on the selection's cases."""

    name: str                      # e.g. "implicit, dtilde = cancel"
    overrides: dict                # the design keys it sets (with_values keywords)
    figures: dict = field(default_factory=dict)  # nominal, noise: worst figures; objective
    admissible: bool = False
    error: str | None = None


@dataclass
class LawChoice:
    """The law fixed for (scheme, preset), and every candidate it was chosen from."""

    scheme: str
    preset: str
    chosen: Candidate | None
    candidates: list[Candidate]

    @property
    def overrides(self) -> dict:
        """The chosen law's design keys (none when nothing was admissible: the preset's law)."""
        return dict(self.chosen.overrides) if self.chosen else {}

    @property
    def why(self) -> str:
        """One sentence on the choice."""
        if self.chosen is None:
            return "no candidate was admissible; the preset's law is kept"
        others = [c for c in self.candidates if c is not self.chosen]
        return (f"{self.chosen.name}: worst max abs(e1) after T2 {self.chosen.figures['objective']:.3g} um"
                + ("; " + "; ".join(f"{c.name}: {_against(c)}" for c in others) if others else "; the only law offered"))


def _against(c: Candidate) -> str:
    if c.error:
        return f"failed to run ({c.error})"
    if not c.admissible:
        return f"not admissible ({c.figures.get('why', '')})"
    return f"{c.figures['objective']:.3g} um"


def candidates(scheme: str, preset: str) -> list[Candidate]:
    """The laws ``scheme`` offers, the preset's own first."""
    base = load_design(scheme, preset)
    mod = get_scheme(scheme)
    specs = specs_for(scheme)
    out = []
    for ctrl in mod.CONTROLLERS:
        dts = specs["design.dtilde"].choices if (ctrl == "implicit" and "design.dtilde" in specs) else (None,)
        for dt in dts:
            over = {"design__controller": ctrl} | ({"design__dtilde": dt} if dt else {})
            out.append(Candidate(f"{ctrl}" + (f", dtilde = {dt}" if dt else ""), over))
    own = (base.controller, base.values.get("design.dtilde", DTILDE_DEFAULT) if "design.dtilde" in specs else None)
    out.sort(key=lambda c: (c.overrides.get("design__controller"), c.overrides.get("design__dtilde")) != own)
    return out


def score(design: Design) -> tuple[dict, bool, str]:
    """(figures, admissible, why not) of one candidate design on the selection's cases."""
    runs = {"nominal": [r for x0 in (tuple(design.get("scenario.x0")), X0_B) for r in run_points(design, _x0_axes(x0))],
            "noise": [r for s in SEEDS for r in run_points(design, [Axis("sim.noise_std", (NOISE_SIGMA,))], seed=s)]}
    figs = {k: worst(v) for k, v in runs.items()}
    bad = ["nominal run fails"] if failed(figs["nominal"]) else []
    if failed(dict(figs["noise"], flip=0.0)):
        bad.append("noisy run lost or diverged")
    objective = max(f["e1"] for f in figs.values())
    out = {"nominal_e1": figs["nominal"]["e1"], "nominal_flip": figs["nominal"]["flip"], "noise_e1": figs["noise"]["e1"],
           "noise_flip": figs["noise"]["flip"], "objective": objective if math.isfinite(objective) else math.inf,
           "why": ", ".join(bad)}
    return out, not bad, out["why"]


def choose(scheme: str, preset: str) -> LawChoice:
    """Score every candidate of (scheme, preset) and fix the law (the rule above)."""
    base = load_design(scheme, preset)
    cands = candidates(scheme, preset)
    for c in cands:
        try:
            d = base.with_values(design__name=f"{base.name}_{c.overrides['design__controller']}"
                                 + (f"_{c.overrides['design__dtilde']}" if "design__dtilde" in c.overrides else ""),
                                 **c.overrides)
            c.figures, c.admissible, _ = score(d)
        except Exception as exc:  # a law that cannot be built or run is not admissible; the others still run
            c.error = str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__
    ok = [c for c in cands if c.admissible]
    chosen = min(ok, key=lambda c: c.figures["objective"]) if ok else None
    return LawChoice(scheme, preset, chosen, cands)
