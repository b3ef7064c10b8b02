"""pt-codegen sweep: the batch simulator against simulate_sampled, the metrics, the plan, the
command (chatter where the sampled condition predicts it, identical results for any split of the
work), and its refusals."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, require_compiler
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.cli import main
from pt_codegen.analysis.conditions.observed import Observations
from pt_codegen.design.design import load_design
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import generated_dir_for
from pt_codegen.sweep.csim import BatchSim, Sources, plant_code, signal_tables
from pt_codegen.sweep.outcome import METRICS, Verdicts, batch_metrics, run_metrics, run_trace
from pt_codegen.sweep.plan import Plan, key_kinds, parse_axis
from pt_codegen.core.spec import DesignError

K0 = (300.0, 3e3, 3e4)
COLUMNS = {"x1": 1, "x2": 2, "xd": 3, "u": 4, "dhat": 5, "d": 6}


@pytest.fixture(scope="module")
def base():
    """sim-a with the explicit control law (the one the sampled condition is about)."""
    return load_design("pteso_ptsmc", "sim-a").with_values(design__controller="explicit")


@pytest.fixture(scope="module")
def sim(base):
    require_compiler("gcc")
    gen = generated_dir_for(base)
    return BatchSim(Sources.from_dir(gen, load_manifest(gen), base))


def _scenario(design):
    return {"a0": design.param("a0"), "a1": design.param("a1"), "b0": design.param("b0"),
            "x1_0": design.get("scenario.x0")[0], "x2_0": design.get("scenario.x0")[1]}


def _sim_of(design):
    gen = generated_dir_for(design)
    return BatchSim(Sources.from_dir(gen, load_manifest(gen), design))


def _batch(sim, design, params, substeps=10):
    n = int(round(design.get("scenario.t_end") / design.Ts))
    tables = signal_tables(design, n, substeps)
    return sim.batch(params, [_scenario(design)] * len(params), [0] * len(params), tables, n, substeps)


def _max_rel_diff(run, trace) -> float:
    """Largest |difference| of the traces, relative to each signal's range."""
    return max(float(np.max(np.abs(getattr(run, name) - trace[:, c])) / max(np.ptp(getattr(run, name)), 1e-300))
               for name, c in COLUMNS.items())


def test_batch_simulator_equals_simulate_sampled(base, sim):
    """One build, k0 set at run time: every trace and metric of the sweep's simulator equals
    simulate_sampled's (generated step through cffi, plant by lambdify) to 1e-12 of its range."""
    trace, done = _batch(sim, base, [{"k0": k0} for k0 in K0])
    for i, k0 in enumerate(K0):
        run = simulate_sampled(base.with_values(controller__k0=k0))
        assert done[i] == len(run.t)
        assert _max_rel_diff(run, trace[i]) <= 1e-12
        mine = run_metrics(trace[i], 0.01, 0.1, False)
        ref = run_metrics(run_trace(run)[0], 0.01, 0.1, False)
        assert all(mine[k] == ref[k] for k in METRICS), (mine, ref)
    # the run order does not matter (8 lanes side by side): the middle run alone is the same
    alone, _ = _batch(sim, base, [{"k0": K0[1]}])
    assert np.array_equal(alone[0], trace[1])


@pytest.mark.parametrize("over", [{"design__controller": "implicit"}, {"design__delay": "1"},
                                  {"design__controller": "explicit", "design__delay": "1"}], ids=str)
def test_batch_simulator_equals_simulate_sampled_other_laws(base, over):
    """The implicit law (pteso_ptsmc's default) and a one-sample computation delay, each its own
    build, equal simulate_sampled too."""
    require_compiler("gcc")
    design = base.with_values(**over)
    trace, done = _batch(_sim_of(design), design, [{}])
    run = simulate_sampled(design)
    assert done[0] == len(run.t) and _max_rel_diff(run, trace[0]) <= 1e-12


def test_planted_defects_are_caught(base, sim):
    """The comparison can fail: 9 sub-steps instead of 10, and the plant's terms summed in
    another order than the Python simulation's (the chattering k0 = 3e3 loop amplifies the last
    bit), each put the traces apart by far more than 1e-12."""
    run = simulate_sampled(base.with_values(controller__k0=3e3))
    trace, _ = _batch(sim, base, [{"k0": 3e3}], substeps=9)
    assert _max_rel_diff(run, trace[0]) > 1e-9
    from pt_codegen.backends.c.printer import CPrinter
    from pt_codegen.lowering.nodes import Return, Var
    from pt_codegen.lowering.ops import Lowerer
    from pt_codegen.model.plant import plant_rhs
    from pt_codegen.sweep.csim import _summed_in_order
    import sympy as sp

    f1, f2 = plant_code(base)
    x1, x2, u, d, a0, a1, b0 = (sp.Symbol(n, real=True) for n in ("x1", "x2", "u", "d", "a0", "a1", "b0"))
    env = {n: Var(n, "double") for n in ("a0", "a1", "b0", "x1", "x2", "u", "d")}
    rhs = plant_rhs(x1, x2, u, d, a0, a1, b0)[1]
    # SymPy's own term order, -a0*x1 - a1*x2 + b0*u + d, summed left to right as it stands
    ops = Lowerer(env, "double").lower([*_summed_in_order(rhs, list(rhs.as_ordered_terms()), "f2"), Return("f2")])
    symbolic_order = "\n".join(CPrinter(False, "X").lines(ops))
    assert symbolic_order != f2
    src = Sources.from_dir(generated_dir_for(base), load_manifest(generated_dir_for(base)), base)
    other = BatchSim(Sources(src.manifest, src.header, src.source, (f1, symbolic_order)))
    trace, _ = _batch(other, base, [{"k0": 3e3}])
    assert _max_rel_diff(run, trace[0]) > 1e-9


def test_metrics_agree_with_the_project_metrics(base, sim):
    """run_metrics against pt_codegen.sim.metrics and the conditions report's du_alternation."""
    from pt_codegen.sim import metrics

    run = simulate_sampled(base)
    m = run_metrics(run_trace(run)[0], 0.01, 0.1, False)
    assert m["max_e1_after_T2"] == run.metrics["max_abs_e1_after_T2"]
    assert m["max_dtilde_after_T1"] == run.metrics["max_abs_dtilde_after_T1"]
    assert m["u_peak"] == run.metrics["u_peak"]
    assert m["tv_u_after_T2"] == metrics.total_variation_in(run.t, run.u, 0.1, None)
    obs = Observations.__new__(Observations)
    object.__setattr__(obs, "rate", "sampled")
    object.__setattr__(obs, "t", run.t)
    object.__setattr__(obs, "u", run.u)
    assert m["flip_fraction_after_T2"] == obs.du_alternation(0.1)
    # diverged runs: figures over the samples before the stop, flagged
    trace = run_trace(run)
    got = batch_metrics(trace, np.array([1000]), np.array([0.01]), np.array([0.1]))
    assert got["diverged"][0] and np.isnan(got["max_e1_after_T2"][0])
    # every windowed figure of an empty window is nan (a run that diverged before T2), none is 0
    early = batch_metrics(trace, np.array([500]), np.array([0.1]), np.array([0.2]))
    for name in ("max_e1_after_T2", "max_dtilde_after_T1", "flip_fraction_after_T2", "tv_u_after_T2"):
        assert np.isnan(early[name][0]), name


def test_closed_form_verdicts_equal_the_full_report(base):
    full, closed = Verdicts({(): base}, "all"), Verdicts({(): base}, "closed")
    assert "sampled.sliding_loop" in closed.keys
    for k0 in K0[1:]:
        d = base.with_values(controller__k0=k0)
        a, c = full(d), closed(d)
        assert all(a[k] == c[k] for k in closed.keys)
        assert c["sampled.sliding_loop"] == (k0 == 3e4)


def test_plan_points_and_monte_carlo(base):
    kinds = key_kinds(base)
    ax = (parse_axis("controller.k0=1:100:3:log", kinds), parse_axis("design.discretization=zoh,rk4", kinds))
    plan = Plan(ax)
    assert len(plan) == 6
    assert [plan.point(i)["controller.k0"] for i in range(0, 6, 2)] == pytest.approx([1.0, 10.0, 100.0])
    assert plan.point(1)["design.discretization"] == "rk4"
    mc = Plan((parse_axis("plant.a0=2.5e6:3.9e6", kinds, True),), samples=50, seed=7)
    draws = [mc.point(i)["plant.a0"] for i in range(50)]
    assert draws == [mc.point(i)["plant.a0"] for i in range(50)]  # a function of (seed, i) alone
    assert 2.5e6 <= min(draws) and max(draws) <= 3.9e6 and len(set(draws)) == 50
    assert Plan(mc.axes, 50, 8).point(0) != mc.point(0)
    for bad in ("controller.k0", "controller.k0=", "controller.k0=1:2", "controller.k0=2:1:3", "controller.k0=0:1:3:log",
                "controller.k0=a,b", "controller.kk=1,2", "design.discretization=1:2:3"):
        with pytest.raises(DesignError):
            parse_axis(bad, kinds)


def _sweep(tmp_path, name, *args):
    out = tmp_path / name
    rc = main(["sweep", "pteso_ptsmc", "--preset", "sim-a", "--quiet", "--no-plots", "--out", str(out), *args])
    return rc, out


@pytest.mark.long
def test_sweep_k0_chatters_where_the_sampled_condition_fails(tmp_path):
    """k0 = 300, 3e3: Ts*Gamma2max*(k1 + k2/k0) = 33.5, 3.53 > 2, the loop chatters; k0 = 3e4:
    0.53 < 2, it does not (explicit control law)."""
    require_compiler("gcc")
    rc, out = _sweep(tmp_path, "k0", "--grid", "controller.k0=300,3e3,3e4", "--grid", "design.controller=explicit",
                     "--workers", "1")
    assert rc == 0
    assert list(pd.read_csv(out / "results.csv")["design.controller"]) == ["explicit"] * 3
    df = pd.read_csv(out / "results.csv")
    assert list(df["controller.k0"]) == list(K0)
    assert list(df["holds:sampled.sliding_loop"]) == [False, False, True]
    assert list(df["flip_fraction_after_T2"] > 0.5) == [True, True, False]
    assert df["flip_fraction_after_T2"].iloc[2] < 0.05
    assert not df["diverged"].any() and (df["bad_status_samples"] == 0).all()
    pq = pd.read_parquet(out / "results.parquet")
    assert list(pq.columns) == list(df.columns) and len(pq) == 3
    assert "sampled.sliding_loop" in (out / "summary.md").read_text()


@pytest.mark.long
def test_results_identical_for_any_workers_and_chunking(tmp_path):
    """A Monte Carlo over the true plant, the gains and sensor noise: the same bytes with 1
    worker in chunks of 5 and 2 workers in chunks of 2."""
    require_compiler("gcc")
    grid = ["--grid", "plant.a0=2.56e6:3.85e6", "--grid", "controller.k0=3e2:3e4:log", "--grid", "sim.noise_std=0:0.01",
            "--samples", "12", "--seed", "5", "--conditions", "closed"]
    rc1, a = _sweep(tmp_path, "a", *grid, "--workers", "1", "--chunk", "5")
    rc2, b = _sweep(tmp_path, "b", *grid, "--workers", "2", "--chunk", "2")
    assert rc1 == rc2 == 0
    assert (a / "results.csv").read_bytes() == (b / "results.csv").read_bytes()
    df = pd.read_csv(a / "results.csv")
    assert len(df) == 12 and df["plant.a0"].between(2.56e6, 3.85e6).all()


def test_bad_input_exit_2(tmp_path, capsys):
    cases = [("--grid", "controller.k0=1:2"), ("--grid", "controller.kk=1,2"), ("--grid", "controller.k0=-1,2"),
             ("--grid", "controller.k0=1,2", "--scheduler", "tcp://127.0.0.1:9", "--timeout", "1")]
    for args in cases:
        rc, out = _sweep(tmp_path, "bad", *args)
        err = capsys.readouterr().err
        assert rc == 2, args
        line = [x for x in err.splitlines() if x.startswith("pt-codegen: error:")]
        assert len(line) == 1 and "Traceback" not in err, err
        assert not (out / "results.csv").exists()
        if "controller.kk=1,2" in args:
            assert "unknown key 'controller.kk'" in err
        if "--scheduler" in args:
            assert "cannot reach a Dask scheduler" in err
    existing = tmp_path / "taken"
    existing.mkdir()
    (existing / "results.csv").write_text("mine\n")
    assert _sweep(tmp_path, "taken", "--grid", "controller.k0=1,2")[0] == 2
    assert (existing / "results.csv").read_text() == "mine\n"


@pytest.mark.slow
def test_ctrl_c_keeps_finished_runs(tmp_path):
    """SIGINT to the whole process group (as Ctrl-C in a terminal): exit 130, valid files with the
    finished runs in order, a summary, no worker left behind."""
    from pt_codegen.sweep.store import done_ranges

    require_compiler("gcc")
    out = tmp_path / "int"
    cmd = [sys.executable, "-m", "pt_codegen.cli", "sweep", "pteso_ptsmc", "--grid", "controller.k0=300:3e4:60:log",
           "--grid", "controller.k1=5:40:60", "--workers", "2", "--chunk", "16", "--quiet", "--conditions", "closed",
           "--out", str(out)]
    p = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while time.time() - t0 < 300 and len(done_ranges(out)) < 3:  # three chunks written (parts/)
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130, err
    df = pd.read_parquet(out / "results.parquet")
    assert 40 <= len(df) < 3600 and df["run"].is_monotonic_increasing and df["run"].is_unique
    assert len(pd.read_csv(out / "results.csv")) == len(df)
    assert "interrupted" in (out / "summary.md").read_text()
    assert len(df) == 16 * len(done_ranges(out))  # every finished chunk is in the results
    time.sleep(2)
    left = subprocess.run(["pgrep", "-g", str(p.pid)], capture_output=True, text=True).stdout.split()
    assert left == [], left


def test_plant_keys_change_the_true_plant_only_unless_retune(base):
    """Without --retune the controller keeps its model: the nominal a0 reproduces the base run
    and another a0 only moves the plant.  With --retune there is one build per a0, and the run
    equals simulate_sampled of the design with that a0 (model and plant alike)."""
    from pt_codegen.sweep.engine import make_context
    from pt_codegen.sweep.worker import run_chunk

    require_compiler("gcc")
    plan = Plan((parse_axis("plant.a0=2.6e6,3.2066e6", key_kinds(base)),))
    fixed = make_context(base, plan, False, conditions="none")
    assert len(fixed.builds) == 1 and fixed.classes["plant.a0"] == "plant"
    rows = run_chunk(fixed, 0, 2)["columns"]
    assert rows["max_e1_after_T2"][1] == simulate_sampled(base).metrics["max_abs_e1_after_T2"]
    true = simulate_sampled(base, plant={"a0": 2.6e6}).metrics  # the controller keeps a0 = 3.2066e6
    assert rows["max_e1_after_T2"][0] == true["max_abs_e1_after_T2"]
    assert rows["max_dtilde_after_T1"][0] == true["max_abs_dtilde_after_T1"]
    retuned = make_context(base, plan, True, conditions="none")
    assert len(retuned.builds) == 2 and retuned.classes["plant.a0"] == "build"
    again = run_chunk(retuned, 0, 2)["columns"]
    other = simulate_sampled(base.with_values(plant__a0=2.6e6)).metrics["max_abs_e1_after_T2"]
    assert again["max_e1_after_T2"][0] == other != rows["max_e1_after_T2"][0]
    assert again["max_e1_after_T2"][1] == rows["max_e1_after_T2"][1]


@pytest.mark.slow
def test_gating_rows_cache_equals_a_fresh_report(base):
    """The condition rows a sweep reads from its disk cache (the second call) are the report's:
    same keys, verdicts, titles and symbolic forms (the cache is keyed by the design and code)."""
    from pt_codegen.analysis.conditions import check_design
    from pt_codegen.sweep.outcome import gating_rows

    gating_rows(base)
    cached, fresh = gating_rows(base), check_design(base, full=False).rows
    assert [(r.key, r.status, r.title, r.symbolic) for r in cached] == \
        [(r.key, r.status, r.title, r.symbolic) for r in fresh]
    other = gating_rows(base.with_values(controller__k0=3e4))
    assert dict((r.key, r.status) for r in other) != dict((r.key, r.status) for r in cached)


def _pandas_rows(cols: dict) -> tuple[dict, str]:
    """The rows as pandas formats them (the reference chunk_rows' CSV text must equal)."""
    from pt_codegen.sweep.rows import FLOAT_FORMAT, NO_ERROR

    df = pd.DataFrame(cols)
    df["error"] = [e or NO_ERROR for e in df["error"]]
    for c in df.columns:
        if c.startswith("holds:"):
            df[c] = df[c].astype("boolean")
    return df.to_dict("list"), df.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")


def test_chunk_rows_csv_equals_pandas():
    """chunk_rows (pyarrow and the csv module, so that workers start without pandas) writes the
    CSV text pandas' to_csv writes, byte for byte, and the same values; a planted defect (floats
    by repr instead of %.17g) is caught."""
    from pt_codegen.sweep import rows

    cols = {"run": np.arange(5, dtype=np.int64), "controller.k0": [300.0, 1e-320, 3e4, 0.1, 1 / 3],
            "design.controller": ["explicit", "implicit", "a,b", 'say "x"', "two\nlines"],
            "design.delay": [0, 1, 0, 1, 0], "max_e1_after_T2": np.array([np.nan, 1.5, np.inf, -0.0, 2.0 ** 0.5]),
            "bad_status_samples": np.array([-1, 0, 3, 0, 0], dtype=np.int64),
            "diverged": np.array([False, True, False, False, True]),
            "holds:x": [True, None, False, True, None], "error": ["", "T1 >= T2, refused", "", "", ""]}
    table, text = rows.chunk_rows(cols)
    values, want = _pandas_rows(cols)
    assert text == want
    got = table.to_pydict()
    for k, v in values.items():
        assert [None if isinstance(x, float) and np.isnan(x) else x for x in got[k]] == \
            [None if (isinstance(x, float) and np.isnan(x)) or x is pd.NA else x for x in v], k
    planted = rows.FLOAT_FORMAT
    try:
        rows.FLOAT_FORMAT = "%r"
        assert rows.chunk_rows(cols)[1] != want
    finally:
        rows.FLOAT_FORMAT = planted
