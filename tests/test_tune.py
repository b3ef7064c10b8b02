"""pt-codegen tune: the search space, the objective, the conditions gate, determinism, Ctrl-C and
bad input.  Each check is shown to fail on a planted defect (a tuner that ignores the
conditions, a broken candidate, a truncated search)."""
from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import require_compiler
from pt_codegen.analysis.conditions import HOLDS, check_design, deployed_rows
from pt_codegen.cli import main
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step, with_run_time_values
from pt_codegen.sim import rules
from pt_codegen.sweep import scoreboard
from pt_codegen.sweep.csim import TRACE
from pt_codegen.tune import feasible, objective, search, space
from pt_codegen.tune.evaluate import Evaluator

ROOT = Path(__file__).resolve().parents[1]


def _cli(tmp: Path, *argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pt_codegen.cli", "tune", *argv], capture_output=True, text=True,
                          cwd=tmp, env={**os.environ, **(env or {})}, timeout=900)


def _search(design, budget: int, seed: int = 0, require=()):
    dims, _ = space.search_space(design)
    ev = Evaluator(design, tuple(d.key for d in dims), objective.cases(design))
    return search.search(design, dims, ev, build_step(design), budget, seed, progress=False, require=require)


def _independently_feasible(design, values: dict, require=()) -> bool:
    """The chosen point re-checked from scratch: a fresh design, ``conditions``' gating rows and
    the deployed rows from a freshly built step (not the tuner's shortcut)."""
    d = feasible.candidate(design, values)
    rows = [r for r in check_design(d, full=False).rows if r.status != "cannot be checked"]
    rows += [r for r in deployed_rows(d) if r.key not in set(feasible.ON_REQUEST) - set(require)]
    return all(r.status == HOLDS for r in rows)


def test_search_space_follows_the_specs_and_the_params_struct():
    """pteso_ptsmc: the controller's k's and c's and the observer's rho0 are searched; the zoh pole
    pattern l1..l3 is folded (held); the prescribed times only with --times."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    dims, folded = space.search_space(d)
    assert [x.key for x in dims] == ["observer.rho0", "controller.c1", "controller.c2", "controller.k0",
                                     "controller.k1", "controller.k2"]
    assert folded == ["observer.l1", "observer.l2", "observer.l3"]
    timed, _ = space.search_space(d, times=True)
    assert {"observer.T1", "controller.T2"} <= {x.key for x in timed}
    k1 = next(x for x in dims if x.key == "controller.k1")
    assert (k1.lo, k1.start, k1.hi) == (20.0 / space.SPAN, 20.0, 20.0 * space.SPAN)


def test_cases_are_the_scoreboards():
    """Nominal, the 8 corners of the scoreboard's grid, its first noise level with its first seed
    (the same seed the scoreboard's first noise run draws); --true moves the grid's centre."""
    d = load_design("pteso_ptsmc", "sim-a")
    cs = objective.cases(d)
    assert len(cs) == 10 and cs[0].id == "nominal" and cs[-1].values["sim.noise_std"] == scoreboard.NOISE[0]
    b0 = sorted({c.values["plant.b0"] for c in cs[1:-1]})
    assert b0 == [d.get("plant.b0") * f for f in (scoreboard.GRID_FACTORS[0], scoreboard.GRID_FACTORS[-1])]
    moved = objective.cases(d, true={"a0": 0.7 * d.get("plant.a0")})
    assert moved[0].values["plant.a0"] == 0.7 * d.get("plant.a0")
    assert len(objective.cases(d.with_values(design__velocity="estimated"), plant="stage")) == 9


def test_saturation_and_loss_are_penalised():
    """The objective's terms on planted traces: a command at its limit in 10 % of the samples adds
    SAT_WEIGHT * 0.1 to the case's error; a diverged case makes J = LOST."""
    d = load_design("pteso_ptsmc", "exp")
    n = 4001
    tr = np.zeros((n, len(TRACE)))
    tr[:, TRACE.index("t")] = np.arange(n) * d.Ts
    tr[: n // 10, TRACE.index("u")] = d.limits[1]
    fig = objective.figures(tr, False, d, objective.windows(d))
    assert fig["sat"] == pytest.approx(0.1, abs=1e-3)
    assert objective.case_error(fig) == pytest.approx(objective.SAT_WEIGHT * fig["sat"], rel=1e-9)
    assert objective.score({"a": fig, "b": {**fig, "diverged": 1.0}}) == (objective.LOST, "b")


#: TV(u) after T2 of the planted chatter [V] (the stage-tuned laws of docs/tune.md: 25.7-629 V).
CHATTER_TV = 300.0


def _chattering(fig: dict, design, t1t2) -> dict:
    """``fig`` with a planted chattering command: u alternating every sample, scaled to
    CHATTER_TV of total variation after T2 (the error left as it was)."""
    n = int(round(1.0 / design.Ts))
    tr = np.zeros((n, len(TRACE)))
    tr[:, TRACE.index("t")] = np.arange(n) * design.Ts
    tr[:, TRACE.index("u")] = (-1.0) ** np.arange(n)
    tr[:, TRACE.index("u")] *= CHATTER_TV / objective.figures(tr, False, design, t1t2)["tv"]
    planted = objective.figures(tr, False, design, t1t2)
    assert planted["flip"] > 0.99 and planted["tv"] == pytest.approx(CHATTER_TV)
    return {**fig, "tv": fig["tv"] + planted["tv"], "flip": planted["flip"]}


@pytest.mark.long
@pytest.mark.parametrize("scheme, preset, plant", [("pteso_ptsmc", "sim-a", "model"),
                                                   ("spteso_ptnsmc", "exp", "stage")])
def test_a_law_chattering_on_the_nominal_case_ranks_below(scheme, preset, plant):
    """The paper's gains' figures on the model (sim-a) and on the simulated stage (exp), and the
    same figures with a chattering command planted into the NOMINAL case only, whose error is not
    the worst: J must rank the planted candidate below (it was blind to this before, when only
    the worst case's TV counted).  Same e1 everywhere, so only the chatter can rank it."""
    require_compiler("gcc")
    d = load_design(scheme, preset)
    dims, _ = space.search_space(d)
    keys = tuple(x.key for x in dims)
    ev = Evaluator(d, keys, objective.cases(d, plant), plant)
    start = {k: d.get(k) for k in keys}
    per = ev.run([feasible.candidate(d, start)], [start])[0]
    j, worst = objective.score(per)
    assert worst != "nominal"
    chat = {**per, "nominal": _chattering(per["nominal"], d, ev.windows)}
    jc, worst_c = objective.score(chat)
    assert worst_c == worst and jc > 1.5 * j


def test_objective_is_worse_on_a_broken_candidate():
    """pteso_ptsmc sim-a: the paper's gains against the same gains with the observer's rho0 cut
    20-fold (d_hat lags the disturbance): J must rise, and the figures must be the sweep's (the
    nominal e1 is the scoreboard's nominal.x0 figure)."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    dims, _ = space.search_space(d)
    keys = tuple(x.key for x in dims)
    ev = Evaluator(d, keys, objective.cases(d))
    good = {k: d.get(k) for k in keys}
    broken = {**good, "observer.rho0": good["observer.rho0"] / 20}
    designs = [feasible.candidate(d, v) for v in (good, broken)]
    per_good, per_broken = ev.run(designs, [good, broken])
    assert objective.score(per_broken)[0] > 2 * objective.score(per_good)[0]
    board = scoreboard.nominal_cases(d)[0].figures["e1"]
    assert per_good["nominal"]["e1"] == board


@pytest.mark.long
def test_deployed_rows_from_the_start_step_equal_a_fresh_build():
    """The tuner computes the deployed rows from the start design's step with the candidate's
    run-time values; they equal the rows of a freshly built step."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    cand = feasible.candidate(d, {"controller.k1": 7.0, "observer.rho0": 30.0, "controller.c1": 4.0})
    short = deployed_rows(cand, with_run_time_values(build_step(d), cand))
    fresh = deployed_rows(cand)
    assert [(r.key, r.status, r.values) for r in short] == [(r.key, r.status, r.values) for r in fresh]


@pytest.mark.long
def test_infeasible_candidates_are_never_chosen():
    """pteso_ptsmc sim-a, 16 candidates: some fail a condition (controller.k2_design for seed 0);
    none of those was simulated, and the chosen point passes an independent check."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    res = _search(d, 16)
    bad = [t for t in res.trials if not t.verdict.ok]
    assert bad and all(not t.figures for t in bad)
    assert res.best is not None and res.best.verdict.ok
    assert _independently_feasible(d, res.best.values)


def test_row_violation_is_graded_in_decades():
    """A failing row's violation is |log10(lhs / rhs)|: the relation's numeric right side (a
    spectral radius < 1) before the row's second number; ungraded figures count UNGRADED."""
    import sympy as sp

    from pt_codegen.analysis.conditions import FAILS, Condition

    rho = sp.Symbol("rho")
    row = Condition("r", "g", "t", "s", "condition", sp.StrictLessThan(rho, 1), (("spectral radius", "1.1"),
                                                                                ("rho", "1000")), FAILS)
    assert feasible.row_violation(row) == pytest.approx(np.log10(1.1))
    k2, bound = sp.symbols("k2 bound")
    row = Condition("r", "g", "t", "s", "condition", sp.StrictGreaterThan(k2, bound), (("k2", "1e6"), ("b", "1e8")),
                    FAILS)
    assert feasible.row_violation(row) == pytest.approx(2.0)
    row = Condition("r", "g", "t", "s", "condition", None, (("margin", "none in range"),), FAILS)
    assert feasible.row_violation(row) == feasible.UNGRADED


@pytest.mark.long
def test_the_constraint_falls_toward_the_feasible_region(monkeypatch):
    """pteso_ptsmc exp: the paper's gains fail controller.k2_design (the D~_eff bound grows as rho0
    falls); raising rho0 alone must lower the graded constraint step by step, and a feasible point
    (gains a search from the paper's start found, rounded) scores 0.  Planted defect: a flat
    violation (every failing row counts 1), which gives the sampler no direction, is caught: the
    constraint no longer falls."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "exp")
    prog = build_step(d)
    feasible_point = {"observer.rho0": 78.0, "controller.c1": 84.0, "controller.c2": 390.0, "controller.k0": 1.2e4,
                      "controller.k1": 47.0, "controller.k2": 1.2e7}
    path = [{"observer.rho0": r} for r in (20.0, 100.0, 200.0)] + [feasible_point]

    def falls() -> bool:
        v = [feasible.check(d, p, prog).violation for p in path]
        return v[0] > v[1] > v[2] > v[3] == 0.0

    assert falls()
    monkeypatch.setattr(feasible, "row_violation", lambda row: 1.0)
    assert not falls()


@pytest.mark.long
def test_a_tuner_that_ignores_the_conditions_is_caught(monkeypatch):
    """Planted defect: every candidate declared feasible.  With the delay margin required, sim-a's
    start (the paper's gains: 0.54 samples) is infeasible; with budget 1 the planted tuner chooses
    it, and the independent check rejects it.  The real tuner chooses nothing."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    assert _search(d, 1, require=feasible.ON_REQUEST).best is None
    real = feasible.check
    monkeypatch.setattr(feasible, "check", lambda *a, **k: feasible.Verdict(real(*a, **k).statuses, ()))
    res = _search(d, 1, require=feasible.ON_REQUEST)
    assert res.best is not None and not _independently_feasible(d, res.best.values, feasible.ON_REQUEST)


def _tune_fteso(tmp: Path, out: str, budget: int, env: dict | None = None, *extra: str):
    return _cli(tmp, "fteso_csmc", "--preset", "exp", "--budget", str(budget), "--seed", "3", "--no-scoreboard",
                "--quiet", "--out", out, *extra, env=env)


@pytest.mark.long
def test_same_seed_gives_byte_identical_design_files(tmp_path):
    """Two runs (under different hash seeds, in this process and on a Dask worker), same seed and
    budget: the same design-file bytes, loadable by generate's --design-file; another seed gives
    another file (so the comparison can fail)."""
    require_compiler("gcc")
    runs = [_tune_fteso(tmp_path, f"r{i}", 12, {"PYTHONHASHSEED": str(h)}, *extra)
            for i, (h, extra) in enumerate(((1, ()), (2, ("--workers", "1"))))]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr[-500:]
    a, b = ((tmp_path / f"r{i}" / "fteso_csmc_exp.toml").read_bytes() for i in range(2))
    assert a == b
    other = _cli(tmp_path, "fteso_csmc", "--preset", "exp", "--budget", "12", "--seed", "4", "--no-scoreboard",
                 "--quiet", "--out", "r2")
    assert other.returncode == 0 and (tmp_path / "r2" / "fteso_csmc_exp.toml").read_bytes() != a
    d = load_design("fteso_csmc", "exp", tmp_path / "r0" / "fteso_csmc_exp.toml")
    tuned = tomllib.loads(a.decode())
    assert d.get("controller.k6") == tuned["controller"]["k6"]
    assert (tmp_path / "r0" / "fteso_csmc_exp_convergence.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.long
def test_ctrl_c_keeps_the_best_so_far(tmp_path):
    """SIGINT after the first batch (the test hook sends it to the process itself): exit 130, the
    best of the first batch written, the report says so."""
    require_compiler("gcc")
    r = _tune_fteso(tmp_path, "cut", 40, {search.INTERRUPT_HOOK: "1"})
    assert r.returncode == 130, r.stderr[-500:]
    rep = (tmp_path / "cut" / "fteso_csmc_exp.md").read_text()
    assert "interrupted by Ctrl-C" in rep and f"({search.BATCH} evaluated" in rep
    assert (tmp_path / "cut" / "fteso_csmc_exp.toml").is_file()


@pytest.mark.parametrize("argv, needle", [
    (["--budget", "0"], "--budget 0: must be an integer in [1, 100000]"),
    (["--seed", "-1"], "--seed -1"),
    (["--workers", "0"], "--workers 0"),
    (["--true", "q0=1"], "--true 'q0=1': expected a0=V,a1=V,b0=V"),
    (["--true", "b0=-1"], "plant.b0"),
    (["--plant", "stage"], "--plant stage"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, needle):
    require_compiler("gcc")
    out = tmp_path / "o"
    code = main(["tune", "pteso_ptsmc", "--preset", "sim-a", "--budget", "2", "--quiet", "--out", str(out), *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and needle in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_unknown_design_file_key_exits_2(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[controller]\nk9 = 1.0\n")
    code = main(["tune", "pteso_ptsmc", "--design-file", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "unknown key 'controller.k9'" in err and len(err.splitlines()) == 1


def test_scoreboard_runs_for_a_baseline():
    """The scoreboard of a tuned baseline (fteso_csmc offers delay 0 only, and its condition set
    has no deployed rows): the delay-1 cases are marked not run, no boundary is predicted, the
    delay-0 code applied late is run.  Before, the scoreboard raised on both (a DesignError for
    design.delay = 1, an AttributeError in the margins' horizon)."""
    require_compiler("gcc")
    d = load_design("fteso_csmc", "exp")
    cases = {c.id: c for c in scoreboard.delay_cases(d)}
    assert all("not run" in cases[k].note for k in ("delay.planned1", "delay.d1_applied0", "delay.d1_applied2"))
    assert cases["delay.d0_applied1"].runs and np.isfinite(cases["delay.d0_applied1"].figures["e1"])
    assert scoreboard.prediction_cases(d, []) == [] and scoreboard.offered_delay_case(d) == []


def _planted_run(design, share: float) -> np.ndarray:
    """A healthy trace on the experiment's 5 Hz sine (10 um amplitude, 0.1 um error, u inside the
    limits) whose |d - d_hat| is twice the switching gain on ``share`` of the rules' judged samples."""
    n = int(round(0.4 / design.Ts)) + 1
    tr = np.zeros((n, len(TRACE)))
    t = np.arange(n) * design.Ts
    col = {c: TRACE.index(c) for c in TRACE}
    tr[:, col["t"]] = t
    tr[:, col["xd"]] = 10.0 - 10.0 * np.cos(2 * np.pi * 5 * t)
    tr[:, col["x1"]] = tr[:, col["xd"]] + 0.1 * np.sin(2 * np.pi * 5 * t)
    tr[:, col["u"]] = 5.0 + 0.5 * np.sin(2 * np.pi * 5 * t)
    tr[:, col["d"]] = tr[:, col["dhat"]] = 5e5 * np.sin(2 * np.pi * 10 * t)
    judged = np.flatnonzero(t >= objective.windows(design)[1])
    gain = design.param(rules.SWITCHING_GAIN[design.scheme])
    tr[judged[: int(share * judged.size)], col["dhat"]] -= 2.0 * gain
    return tr


@pytest.mark.parametrize("scheme", ["spteso_ptnsmc", "fteso_csmc", "pteso_ptsmc"])
def test_a_candidate_breaking_the_sliding_precondition_scores_worse(scheme):
    """The same candidate's figures with |d - d_hat| >= the switching gain planted on 10 % of the
    judged samples of one case, against 4 % (inside the rules' 5 %) and none: the planted one
    scores worse, and by the rules' threshold (4 % is not penalised).  The objective before
    (e1, TV, sat only) gave all three the same J.  And graded: 20 % scores worse than 10 %."""
    d = load_design(scheme, "exp")
    w = objective.windows(d)
    fig = {s: objective.figures(_planted_run(d, s), False, d, w) for s in (0.0, 0.04, 0.10, 0.20)}
    assert fig[0.10]["e1"] == fig[0.0]["e1"] and fig[0.10]["tv"] == fig[0.0]["tv"]
    j = {s: objective.score({"nominal": fig[0.0], "corner": f})[0] for s, f in fig.items()}
    assert j[0.04] == j[0.0] and fig[0.0]["rules"] == 0.0
    assert j[0.10] > 2 * j[0.0] and j[0.20] > j[0.10]
    for share, flagged in ((0.10, {"sliding"}), (0.04, set())):  # the report flags by the same rule
        c = {n: _planted_run(d, share)[:, i] for i, n in enumerate(TRACE)}
        m = rules.judge(d.scheme, d, c["t"], c["x1"] - c["xd"], c["xd"], c["u"], c["d"], c["dhat"], c["x1"], *w)
        assert set(m["flags"]) == flagged
