"""pt-codegen sweep --plant stage: the batch simulator's stage (C printed from
pt_codegen.model.stage.EQUATIONS) against the Python stage of pt_codegen.sim.experiment.simulate_on_stage,
the sweep's rows against the same runs in Python, the planted defects that comparison catches,
and the refusals."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import require_compiler
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.cli import main
from pt_codegen.design.design import load_design
from pt_codegen.toolchain.steppers import generated_dir_for
from pt_codegen.sweep import csim, cstage
from pt_codegen.sweep.csim import TRACE, BatchSim, Sources, signal_tables
from pt_codegen.sweep.outcome import METRICS, run_metrics

SIGNALS = [c for c in TRACE if c not in ("t", "status")]
#: (step params, true plant, stage keys, x0, noise seed) of the compared runs
RUNS = [({}, {}, {}, (0.0, 0.0), 1),
        ({"k0": 3e3}, {"a0": 2.7e6, "b0": 6.1e7}, {"bw_alpha": 0.6, "noise_rms": 0.0}, (2.0, -50.0), 2),
        ({"k0": 3e4, "k1": 8.0}, {"a1": 2800.0}, {"quantum": 0.0, "bw_B": 0.02, "amp_gain": 8.0, "v_max": 10.0},
         (0.0, 0.0), 3)]


@pytest.fixture(scope="module")
def exp():
    """The experiment preset (velocity estimated: the stage measures position only), with the
    explicit control law: its gains are pure run-time parameters (the implicit law's Newton
    iteration count is chosen from the gains at generation, see test_stage_implicit_law)."""
    return load_design("pteso_ptsmc", "exp").with_values(design__controller="explicit")


def _src(design) -> Sources:
    gen = generated_dir_for(design)
    return Sources.from_dir(gen, load_manifest(gen), design, stage=True)


def _c_runs(sim: BatchSim, design, substeps: int = 4, runs=RUNS, seed_shift: int = 0):
    n = int(round(design.get("scenario.t_end") / design.Ts))
    ref, _ = signal_tables(design, n, 1)
    stages = [cstage.stage_for(design, true, over, substeps) for _, true, over, _, _ in runs]
    noise = cstage.noise_table(stages, [r[4] + seed_shift for r in runs], n)
    structs = [cstage.struct_values(st, r[3]) for st, r in zip(stages, runs)]
    return sim.stage_batch([r[0] for r in runs], structs, noise, ref, n, substeps), stages, n


def _python_runs(design, stages, n, runs=RUNS):
    out = []
    for (params, _, _, x0, seed), st in zip(runs, stages):
        d = design.with_values(**{f"controller__{k}": v for k, v in params.items()}, scenario__x0=list(x0))
        out.append(cstage.python_run(d, st, seed, n))
    return out


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |difference| of two traces, relative to each signal's range in ``a``."""
    cols = [TRACE.index(c) for c in SIGNALS]
    return max(float(np.max(np.abs(a[:, c] - b[:, c])) / max(np.ptp(a[:, c]), 1e-300)) for c in cols)


@pytest.fixture(scope="module")
def reference(exp):
    """The Python stage's runs (simulate_on_stage, the generated step through cffi)."""
    require_compiler("gcc")
    (trace, done), stages, n = _c_runs(BatchSim(_src(exp)), exp)
    return (trace, done), _python_runs(exp, stages, n), n


def test_stage_batch_equals_simulate_on_stage(reference):
    """Noise, quantization, hysteresis, clipping, a true plant apart from the model, an initial
    state, gains at run time: every trace equals simulate_on_stage's to 1e-12 of its range (in
    fact bit for bit), and so do the sweep's metrics of them."""
    (trace, done), py, n = reference
    for i, ref in enumerate(py):
        assert done[i] == n
        assert np.array_equal(ref[:, TRACE.index("status")], trace[i][:, TRACE.index("status")])
        assert _rel(ref, trace[i]) <= 1e-12
        assert np.array_equal(ref, trace[i])
        mine, theirs = run_metrics(trace[i], 0.02, 0.04, False), run_metrics(ref, 0.02, 0.04, False)
        assert all(mine[k] == theirs[k] or (mine[k] != mine[k] and theirs[k] != theirs[k]) for k in METRICS)
    v_max = RUNS[2][2]["v_max"] / RUNS[2][2]["amp_gain"]
    assert np.max(py[2][:, TRACE.index("u")]) > v_max  # the clipped run does reach the clip


def test_stage_implicit_law():
    """The implicit law (the preset's default; its own build) on the stage, with the true plant
    and stage keys apart from the defaults: bit for bit too."""
    require_compiler("gcc")
    design = load_design("pteso_ptsmc", "exp")
    runs = [({}, {}, {}, (0.0, 0.0), 4), ({}, {"a0": 3.5e6}, {"bw_alpha": 0.1, "noise_rms": 0.02}, (1.0, 0.0), 5)]
    (trace, done), stages, n = _c_runs(BatchSim(_src(design)), design, runs=runs)
    for ref, tr in zip(_python_runs(design, stages, n, runs), trace):
        assert _rel(ref, tr) <= 1e-12 and np.array_equal(ref, tr)


def _planted(monkeypatch, exp, edit_functions=None, edit_source=None):
    src = _src(exp)
    if edit_functions:
        new = edit_functions(src.stage)
        assert new != src.stage
        src = Sources(src.manifest, src.header, src.source, src.plant, src.delay, new)
    if edit_source:
        real = csim.stage_source
        monkeypatch.setattr(csim, "stage_source", lambda *a: edit_source(real(*a)))
    return BatchSim(src)


def _d_before(s: str) -> str:
    after = s[s.index("        /* PiezoStage.lumped_disturbance"):s.index("        if (!(isfinite(x1)")]
    return s.replace(after, "").replace("        volts = v;\n", "        volts = v;\n" + after)


DEFECTS = {
    # the mechanics typed by hand in the paper's order instead of printed from EQUATIONS: a
    # last-bit difference that the quantized sensor keeps near 1e-13, caught by the bit check only
    "hand-typed mechanics": dict(bits_only=True, edit_functions=lambda s: s.replace("V * b0 / gain - a0 * h - a0 * x1 - a1 * x2",
                                                                    "-a0 * x1 - a1 * x2 + V * b0 / gain - a0 * h")),
    # the Bouc-Wen slope with the sign of its G term flipped on the rising branch
    "Bouc-Wen G sign": dict(edit_functions=lambda s: s.replace("(A - B * h - G * fabs(h))", "(A - B * h + G * fabs(h))")),
    # the lumped disturbance recorded before the sample's integration instead of after (its
    # value moves by ~1e-15 of its range: the bit check)
    "d before integration": dict(bits_only=True, edit_source=lambda s: _d_before(s)),
    # the amplifier's upper voltage limit left out
    "no v_max clip": dict(edit_source=lambda s: s.replace("if (v > s->v_max) {", "if (0) {")),
    # the quantizer rounding down instead of to nearest
    "quantizer floor": dict(edit_source=lambda s: s.replace("nearbyint(raw / s->quantum)", "floor(raw / s->quantum)")),
}


@pytest.mark.parametrize("name", DEFECTS)
def test_planted_defects_are_caught(monkeypatch, exp, reference, name):
    """Each defect puts some run's trace apart from the Python stage's by more than 1e-12 (the
    hand-typed mechanics: not bit for bit)."""
    require_compiler("gcc")
    _, py, n = reference
    defect = dict(DEFECTS[name])
    bits_only = defect.pop("bits_only", False)
    (trace, _), _, _ = _c_runs(_planted(monkeypatch, exp, **defect), exp)
    worst = max(_rel(ref, tr) for ref, tr in zip(py, trace))
    assert worst > 0 and not all(np.array_equal(ref, tr) for ref, tr in zip(py, trace))
    assert (worst <= 1e-12) if bits_only else (worst > 1e-12), worst


def test_other_substeps_and_noise_are_caught(exp, reference):
    """3 sub-steps instead of the stage's 4, and another noise seed, are caught too."""
    _, py, n = reference
    sim = BatchSim(_src(exp))
    (trace, _), _, _ = _c_runs(sim, exp, substeps=3)
    assert min(_rel(ref, tr) for ref, tr in zip(py, trace)) > 1e-9
    (trace, _), _, _ = _c_runs(sim, exp, seed_shift=1)
    assert _rel(py[0], trace[0]) > 1e-9


def test_sweep_rows_equal_the_python_stage(exp):
    """The sweep's chunk function with --plant stage: each row's metrics are those of
    simulate_on_stage for the same run (its values, its noise seed)."""
    from pt_codegen.sweep.engine import make_context
    from pt_codegen.sweep.plan import Plan, key_kinds, parse_axis
    from pt_codegen.sweep.worker import run_chunk

    require_compiler("gcc")
    kinds = key_kinds(exp, "stage")
    plan = Plan(tuple(parse_axis(g, kinds) for g in ("controller.k0=300,3e4", "plant.a0=2.8e6", "stage.bw_alpha=0.2,0.5")))
    ctx = make_context(exp, plan, False, conditions="none", plant="stage")
    assert ctx.substeps == cstage.DEFAULT_SUBSTEPS and ctx.classes["stage.bw_alpha"] == "stage"
    rows = run_chunk(ctx, 0, len(plan))["columns"]
    n = int(round(exp.get("scenario.t_end") / exp.Ts))
    for i in range(len(plan)):
        pt = plan.point(i)
        d = exp.with_values(controller__k0=pt["controller.k0"])
        st = cstage.stage_for(d, {"a0": pt["plant.a0"]}, {"bw_alpha": pt["stage.bw_alpha"]}, 4)
        want = run_metrics(cstage.python_run(d, st, plan.noise_seed(i), n), 0.02, 0.04, False)
        assert all(rows[k][i] == want[k] for k in METRICS), (i, {k: (rows[k][i], want[k]) for k in METRICS})


def _sweep(tmp_path, *args):
    out = tmp_path / "o"
    return main(["sweep", "pteso_ptsmc", "--quiet", "--no-plots", "--workers", "1", "--out", str(out), *args]), out


@pytest.mark.parametrize("args, says", [
    (("--preset", "sim-a", "--plant", "stage", "--grid", "controller.k0=300,3e3"), "measured velocity 'v'"),
    (("--preset", "exp", "--plant", "stage", "--delay", "1", "--grid", "controller.k0=300"), "allowed design.delay = 0"),
    (("--preset", "exp", "--grid", "stage.bw_alpha=0.1,0.2"), "give --plant stage"),
    (("--preset", "exp", "--plant", "stage", "--grid", "stage.bw_alpha=0.1,1.5"), "stage.bw_alpha = 1.5: allowed in [0, 1)"),
    (("--preset", "exp", "--plant", "stage", "--grid", "stage.v_max=-30,100"), "stage.v_max = -30.0: allowed > stage.v_min"),
    (("--preset", "exp", "--plant", "stage", "--grid", "stage.noise=0,1"), "unknown key 'stage.noise'"),
    (("--preset", "exp", "--plant", "stage", "--grid", "sim.noise_std=0,1"), "allowed instead: stage.noise_rms"),
    (("--preset", "exp", "--plant", "stage", "--grid", "scenario.d_amplitude=0,1"), "does not use scenario.d_amplitude"),
], ids=lambda x: x if isinstance(x, str) else None)
def test_bad_stage_input_exit_2(tmp_path, capsys, args, says):
    require_compiler("gcc")
    rc, out = _sweep(tmp_path, *args)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("pt-codegen: error:")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert says in lines[0], lines[0]
    assert not (out / "results.csv").exists()


STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-fsyntax-only"]


def _strict(src: Sources, gen, text: str | None = None):
    import subprocess
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "sim.c"
        f.write_text(src.sim_source() if text is None else text)
        return subprocess.run(["gcc", *STRICT, f"-I{gen}", str(f)], capture_output=True, text=True)


@pytest.mark.parametrize("over", [{}, {"design__delay": "1"}, {"design__precision": "single"}], ids=str)
def test_batch_simulator_is_strict_clean(over):
    """The batch simulator's C (plant model and stage) compiles under the project's strict flags;
    the planted defect: without its (void) of the delay buffer, -Werror rejects it."""
    require_compiler("gcc")
    design = load_design("pteso_ptsmc", "exp").with_values(**over)
    gen = generated_dir_for(design)
    src = Sources.from_dir(gen, load_manifest(gen), design, stage=True)
    res = _strict(src, gen)
    assert res.returncode == 0, res.stderr
    if not over:
        bad = _strict(src, gen, src.sim_source().replace("(void)held;", ""))
        assert bad.returncode != 0 and "held" in bad.stderr


def test_crossed_stage_limits_refuse_that_run_only(exp):
    """stage.v_min and stage.v_max each allowed, but crossed in one run: that run gets its error
    (and no figures), the others are simulated."""
    from pt_codegen.sweep.engine import make_context
    from pt_codegen.sweep.plan import Plan, check_values, key_kinds, parse_axis
    from pt_codegen.sweep.worker import run_chunk

    require_compiler("gcc")
    kinds = key_kinds(exp, "stage")
    plan = Plan(tuple(parse_axis(g, kinds) for g in ("stage.v_min=-20,60", "stage.v_max=50,120")))
    check_values(plan, exp, False)  # each value alone is allowed
    rows = run_chunk(make_context(exp, plan, False, conditions="none", plant="stage"), 0, len(plan))["columns"]
    assert rows["error"] == ["", "", "stage.v_max = 50.0: allowed > stage.v_min = 60.0", ""]
    assert np.isnan(rows["max_e1_after_T2"][2]) and np.isfinite(rows["max_e1_after_T2"][[0, 1, 3]]).all()
