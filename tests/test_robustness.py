"""pt-codegen robustness: the scoreboard's runs (delays set apart from the code, the error inside
the samples, the observed boundary), its verdicts and its output folder.  Each check is shown to
fail on a planted defect."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import require_compiler
from pt_codegen.cli import main
from pt_codegen.design.design import load_design
from pt_codegen.sweep import scoreboard as sb
from pt_codegen.sweep import scoreboard_report as rep


#: The law issue 18 measured (d~ emulated, the whole miss cancelled, d held in the velocity bias): its figures are the issue's.
ISSUE_LAW = {"design__dtilde": "emulate", "design__miss_gain": 1.0, "design__bias": "d_held", "design__estimate": "prior"}


@pytest.fixture(scope="module")
def sim_a():
    require_compiler("gcc")
    return load_design("pteso_ptsmc", "sim-a").with_values(**ISSUE_LAW)


def test_unplanned_delay_is_applied_by_the_simulator(sim_a):
    """Delay-0 code with its command applied one sample late chatters (issue 18: flip 0.307,
    max|e1| 0.0323 um); applied at once it does not.  A FIFO that ignored ``applied`` would give
    the same figures for both (the planted defect this catches)."""
    x0 = sb._x0_axes(sim_a.get("scenario.x0"))
    now = sb.run_points(sim_a, x0)[0]["figures"]
    late = sb.run_points(sim_a, x0, applied=1)[0]["figures"]
    assert now["flip"] <= sb.FLIP_MAX and late["flip"] > 0.25
    assert late["e1"] == pytest.approx(0.0323, rel=0.01) and now["e1"] == pytest.approx(5.44e-4, rel=0.01)


def test_two_samples_late_differs_from_one(sim_a):
    """Delay-1 code of issue 18's law (with the last miss carried over the predicted sample, as
    every delay-1 law now does: 2.9e-3 um without it): applied one late (planned) tracks to
    9.6e-4 um; two late and at once it runs away."""
    d1 = sim_a.with_values(design__delay="1")
    x0 = sb._x0_axes(sim_a.get("scenario.x0"))
    e = {a: sb.run_points(d1, x0, applied=a)[0]["figures"]["e1"] for a in (0, 1, 2)}
    assert e[1] == pytest.approx(9.57e-4, rel=0.01)
    assert e[0] > 1e3 and e[2] > 1e3 and e[0] != e[2]


def test_inner_error_reintegrates_the_held_samples(sim_a):
    """The re-integration between samples lands on the next recorded sample (so it integrates the
    plant the simulator integrated), and it sees a command the trace did not hold: corrupting one
    held u after T2 raises the inside-samples error (a defect it must catch)."""
    from pt_codegen.sweep.engine import make_context
    from pt_codegen.sweep.plan import Plan
    from pt_codegen.sweep.worker import run_chunk

    plan = Plan(tuple(sb._x0_axes(sim_a.get("scenario.x0"))), None, 0)
    tr = run_chunk(make_context(sim_a, plan, False, None, "none", True), 0, 1)["traces"][0]
    true = {k: sim_a.get(f"plant.{k}") for k in ("a0", "a1", "b0")}
    t2 = sim_a.param("T2")
    clean = sb.inner_max_e1(sim_a, tr, true, t2)
    at_samples = float(np.max(np.abs(tr[tr[:, 0] >= t2 - 1e-12, 1] - tr[tr[:, 0] >= t2 - 1e-12, 3])))
    assert at_samples <= clean <= 1.05 * at_samples
    bad = tr.copy()
    k = int(np.argmax(bad[:, 0] >= t2)) + 500
    bad[k, 4] += 0.05  # a held command the loop did not apply
    assert sb.inner_max_e1(sim_a, bad, true, t2) > 2 * clean
    # the end of each re-integrated interval is the next sample (same plant, same held u)
    f, _ = sb._lambdified(sim_a, true)
    idx = np.arange(k, k + 1)
    *_, (_, a, _) = sb.held_intervals(f, tr[idx, 0], tr[idx, 1], tr[idx, 2], tr[idx, 4], sim_a.Ts / 10, 10)
    assert a[0] == pytest.approx(tr[k + 1, 1], abs=1e-9)


def test_b0_boundary_is_where_the_loop_alternates(sim_a):
    """The observed b0 boundary of today's law: issue 18 saw alternation start between x1.595
    and x1.600; the bisection brackets it to 0.5 %.  A failure test that never fired (planted:
    FLIP_MAX = inf with LOST_UM = inf) would report the scan's end instead."""
    good, bad = sb.scan_boundary(sim_a, "plant.b0", "high")
    assert 1.59 <= good < bad <= 1.61 and bad / good - 1 <= sb.RESOLUTION
    old = sb.FLIP_MAX, sb.LOST_UM
    try:
        sb.FLIP_MAX, sb.LOST_UM = math.inf, math.inf
        assert sb.scan_boundary(sim_a, "plant.b0", "high") == (sb.SCAN_RANGE["plant.b0"][1], math.inf)
    finally:
        sb.FLIP_MAX, sb.LOST_UM = old


def test_runs_of_two_base_designs_in_one_process_do_not_mix(sim_a):
    """The worker caches designs and signal tables by the base design too: exp's nominal run
    after sim-a's is exp's own (issue 18 figure 7.99e-3 um), not sim-a's."""
    sb.run_points(sim_a, sb._x0_axes((20.0, 0.0)))
    exp = load_design("pteso_ptsmc", "exp").with_values(**ISSUE_LAW)
    got = sb.run_points(exp, sb._x0_axes((20.0, 0.0)))[0]["figures"]
    alone = {"e1": 7.99e-3, "tv": 4.454, "flip": 8.338e-4}  # exp's figures in a fresh process
    assert {k: got[k] for k in alone} == pytest.approx(alone, rel=1e-3)


def test_verdicts_fail_on_a_broken_target():
    """A row passes only when each target holds; a non-finite figure never holds."""
    ok = sb.Case("nominal.x0", "n", {"e1": 1e-5, "e1_inner": 2e-5, "flip": 0.0, "tv": 1.0})
    worse = sb.Case("nominal.x0", "n", {"e1": 1e-5, "e1_inner": 6e-5, "flip": 0.0, "tv": 1.0})
    lost = sb.Case("scan.b0.high", "s", {"boundary": math.nan})
    got = rep.rows([ok, worse, lost], "pteso_ptsmc", "sim-a")
    assert [r["pass"] for r in got] == [True, False, False]
    assert rep.rows([ok], "pteso_ptsmc", "sim-b")[0]["pass"] is None


def test_out_folder_of_the_user_is_refused(tmp_path, capsys):
    """A folder holding a file the command did not make: one line, exit 2, the file untouched
    (the shared rule of pt_codegen.codegen.outfolder, checked before any run)."""
    (tmp_path / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["robustness", "pteso_ptsmc", "--preset", "sim-a", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "notes.txt" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "notes.txt").read_text(encoding="utf-8") == "mine"


@pytest.mark.slow
def test_scoreboard_command_writes_its_folder(tmp_path, sim_a):
    """The whole scoreboard of sim-a: exit 1 (the default law still fails targets: noise, delay),
    the files it lists, byte-identical on a second run into the same folder."""
    out = tmp_path / "rb"
    assert main(["robustness", "pteso_ptsmc", "--preset", "sim-a", "--out", str(out)]) == 1
    data = json.loads((out / rep.JSON_NAME).read_text(encoding="utf-8"))
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == data["files"]
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["robustness", "pteso_ptsmc", "--preset", "sim-a", "--out", str(out)]) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first


@pytest.mark.long
def test_noise_rows_run_the_law_built_for_the_stated_noise(monkeypatch):
    """sigma = 1e-2: the law built for the stated design.noise_std meets issue 18's target (<= 6e-3
    um, TV(u) <= 12 V) and the unstated law beside it does not; planted defect: the stated row
    run on the unstated design -> the two rows agree and the target fails."""
    require_compiler("gcc")
    monkeypatch.setattr(sb, "NOISE", (1e-2,))
    d = load_design("pteso_ptsmc", "sim-a")
    rows = {c.id: c.figures for c in sb.noise_cases(d)}
    assert rows["noise.0.01"]["e1"] <= 6e-3 and rows["noise.0.01"]["tv"] <= 12.0
    assert rows["noise.0.01.unstated"]["e1"] > 6e-3
    monkeypatch.setattr(sb, "_stated", lambda design, sigma: design)
    planted = {c.id: c.figures for c in sb.noise_cases(d)}
    assert planted["noise.0.01"]["e1"] > 6e-3
