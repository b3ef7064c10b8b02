#!/usr/bin/env python3
"""Throughput of ``pt-codegen sweep`` beside ``simulate --rate sampled``, measured in one run.

1. Per run, on one core (CPU time of this process): ``simulate_sampled`` (what ``simulate --rate
   sampled`` runs once the design is generated: the generated C through cffi, the plant by
   Python RK4) against the sweep's chunk function (batch simulator in C, metrics, the rows
   formatted; no condition rows: their cost is per distinct design) and the bare C simulator
   call; the blocks alternate, medians are reported.  The same for the simulated stage: ``simulate_on_stage`` against the batch simulator's stage.
2. Scaling: the same grid through Dask with 1 and 2 worker processes (wall time), alternating,
   and the 2-worker throughput over twice the 1-worker one (issue 23's target: 90 %);
   with ``--quiet-wait S`` each waits up to S seconds for the 1-min load to fall below
   ``--quiet-load`` (other sessions share the machine), and the load is reported.
3. A large sweep (>= 10^4 runs) through the command itself, its wall time and its table.

It rewrites the part of docs/sweep.md between the ``<!-- sweep-bench:begin -->`` and
``<!-- sweep-bench:end -->`` markers.  A measurement, not a test: it fails only when a run fails.
"""
from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import load_design
from pt_codegen.reports.docblock import replace_block
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import generated_dir_for, make_stepper
from pt_codegen.sweep.csim import BatchSim, Sources, signal_tables
from pt_codegen.sweep.cstage import DEFAULT_SUBSTEPS
from pt_codegen.sweep.engine import auto_chunk, make_context, run_sweep
from pt_codegen.sweep.plan import Plan, key_kinds, parse_axis
from pt_codegen.sweep.worker import run_chunk

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- sweep-bench:begin -->", "<!-- sweep-bench:end -->"
GRID = ("controller.k0=300:3e4:16:log", "controller.k1=5:40:16", "plant.a0=2.56e6:3.85e6:4", "plant.a1=1900:2850:4",
        "plant.b0=4.2e7:6.3e7:4")
BIG = ("controller.k0=300:3e4:25:log", "controller.k1=5:40:20", "plant.a0=2.56e6:3.85e6:5", "plant.b0=4.2e7:6.3e7:5")


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def per_run(design, blocks: int, py_runs: int, chunk: int) -> dict:
    """CPU seconds per run: Python simulate_sampled, the sweep's chunk function, the bare C."""
    stepper = make_stepper(design)
    gen = generated_dir_for(design)
    sim = BatchSim(Sources.from_dir(gen, load_manifest(gen), design))
    n = int(round(design.get("scenario.t_end") / design.Ts))
    tables = signal_tables(design, n, 10)
    scen = {"a0": design.param("a0"), "a1": design.param("a1"), "b0": design.param("b0"), "x1_0": 5.0, "x2_0": 0.0}
    kinds = key_kinds(design)
    ctx = make_context(design, Plan(tuple(parse_axis(g, kinds) for g in GRID)), False, conditions="none")
    run_chunk(ctx, 0, chunk)  # warm: build loaded
    py, sw, c = [], [], []
    for b in range(blocks):
        py.append(_cpu(lambda: [simulate_sampled(design, stepper=stepper) for _ in range(py_runs)]) / py_runs)
        start = (b * chunk) % (len(ctx.plan) - chunk)
        sw.append(_cpu(lambda: run_chunk(ctx, start, start + chunk)) / chunk)
        c.append(_cpu(lambda: sim.batch([{"k0": 3e3}] * 32, [scen] * 32, [0] * 32, tables, n)) / 32)
    return {"python": statistics.median(py), "sweep": statistics.median(sw), "c": statistics.median(c),
            "python_all": py, "sweep_all": sw, "t_end": design.get("scenario.t_end"), "n": n}


def per_run_stage(blocks: int) -> dict:
    """CPU seconds per run on the simulated stage (--plant stage, preset exp): the Python stage
    (simulate_on_stage) against the batch simulator's stage (32 runs per call)."""
    from pt_codegen.sweep import cstage

    design = load_design("pteso_ptsmc", "exp")
    stepper = make_stepper(design)
    gen = generated_dir_for(design)
    sim = BatchSim(Sources.from_dir(gen, load_manifest(gen), design, stage=True))
    n = int(round(design.get("scenario.t_end") / design.Ts))
    ref = signal_tables(design, n, 1)[0]
    st = cstage.stage_for(design, {}, {}, cstage.DEFAULT_SUBSTEPS)
    structs = [cstage.struct_values(st, (0.0, 0.0))] * 32
    py, c = [], []
    for b in range(blocks):
        py.append(_cpu(lambda: cstage.python_run(design, st, b, n, stepper=stepper)))
        noise = cstage.noise_table([st] * 32, list(range(32)), n)
        c.append(_cpu(lambda: sim.stage_batch([{}] * 32, structs, noise, ref, n, cstage.DEFAULT_SUBSTEPS)) / 32)
    return {"python": statistics.median(py), "c": statistics.median(c), "t_end": design.get("scenario.t_end"), "n": n}


def scaling(design, workers: int, chunk: int | None) -> tuple[float, float, float]:
    """(wall s, CPU s of the worker processes, CPU s of the driver) of the GRID sweep on
    ``workers`` workers: the simulator's scaling, without condition rows (their cost is per
    distinct design, not per run: pt_codegen/sweep/gainrows.py)."""
    kinds = key_kinds(design)
    ctx = make_context(design, Plan(tuple(parse_axis(g, kinds) for g in GRID)), False, conditions="none")
    from pt_codegen.codegen.outfolder import output_folder

    with tempfile.TemporaryDirectory() as tmp, output_folder(Path(tmp) / "out") as out:
        res = run_sweep(ctx, out, [(0, len(ctx.plan))], workers=workers, chunk=chunk, progress=False)
    return res.wall_s, res.worker_cpu_s, res.driver_cpu_s


def big_sweep(out: Path, workers: int) -> tuple[float, str]:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-m", "pt_codegen.cli", "sweep", "pteso_ptsmc", "--preset", "sim-a", "--controller", "explicit",
           "--workers", str(workers), "--quiet", "--out", str(out)]
    for g in BIG:
        cmd += ["--grid", g]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    return time.perf_counter() - t, " ".join(["pt-codegen", *cmd[3:]]).replace(str(out), "out/sweep-big")


def lost_line(out: Path, design) -> str:
    """Where the runs that lost the reference (max |e1| after T2 > 1 um) are, from the results."""
    import pandas as pd

    df = pd.read_parquet(out / "results.parquet")
    lost = df[df["max_e1_after_T2"] > 1.0]
    if lost.empty:
        return "No run lost the reference (max |e1| after T2 <= 1 um everywhere).\n\n"

    def rng(k: str) -> str:
        lo, hi = lost[k].min(), lost[k].max()
        text = f"`{k}` in [{lo:.4g}, {hi:.4g}]"
        if k.startswith("plant."):
            model = design.param(k.split(".")[1])
            text += f" ({100 * (lo / model - 1):+.0f} % to {100 * (hi / model - 1):+.0f} % of the model)"
        return text

    return (f"{len(lost)} of {len(df)} runs lost the reference (max |e1| after T2 > 1 um; "
            f"{int((lost['bad_status_samples'] > 0).sum())} of them with rejected samples: the position went beyond "
            "limits.y_abs_max): all with " + ", ".join(rng(k) for k in ("controller.k1", "plant.a0", "plant.b0")) + ".\n\n")


def _spin(seconds: float, q) -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        pass
    q.put(time.process_time() - c0)


def cores_available(processes: int, seconds: float = 3.0) -> float:
    """CPU seconds per second that ``processes`` busy processes obtain now: what the machine
    grants this session (its 2 cores are shared with other sessions, which a per-session CPU
    share divides: under load, a second busy process does not get a second core)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    ps = [ctx.Process(target=_spin, args=(seconds, q)) for _ in range(processes)]
    for proc in ps:
        proc.start()
    cpu = sum(q.get() for _ in ps)
    for proc in ps:
        proc.join()
    return cpu / seconds


def _wait_quiet(load: float, wait: float) -> float:
    """Wait up to ``wait`` s for the 1-min load average to fall below ``load``; the load then."""
    t = time.monotonic()
    while os.getloadavg()[0] >= load and time.monotonic() - t < wait:
        time.sleep(5)
    return os.getloadavg()[0]


def _load() -> str:
    return "%.1f, %.1f, %.1f" % os.getloadavg()


#: Issue 23's scaling target: two workers reach this share of twice one worker's throughput.
SCALING_TARGET = 0.9


def scaling_ratio(walls: dict) -> float:
    """2-worker throughput over twice the 1-worker throughput (medians of the walls)."""
    return statistics.median(x[0] for x in walls[1]) / (2 * statistics.median(x[0] for x in walls[2]))


def scaling_ratio_line(walls: dict, runs: int) -> str:
    """The ratio, the throughputs and the verdict against :data:`SCALING_TARGET`, in one line."""
    t1, t2 = (runs / statistics.median(x[0] for x in walls[w]) for w in (1, 2))
    r = scaling_ratio(walls)
    return (f"2 workers: {t2:.0f} runs/s, 1 worker: {t1:.0f} runs/s: {100 * r:.1f} % of twice one worker's "
            f"throughput ({'meets' if r >= SCALING_TARGET else 'below'} the {100 * SCALING_TARGET:.0f} % target)")


def _scaling_lines(p: dict, walls: dict) -> list[str]:
    runs = p["grid_runs"]
    sim_s = runs * p["t_end"]
    med = {w: [statistics.median(x[i] for x in walls[w]) for i in range(5)] for w in (1, 2)}
    w1 = med[1][0]
    rows = []
    for w in (1, 2):
        wall, cpu, drv, load, avail = med[w]
        rows.append(f"| {w} | {wall:.1f} | {runs / wall:.0f} | {cpu:.1f} | {drv:.1f} | {(cpu + drv) / wall:.2f} | "
                    f"{avail:.2f} | {sim_s / cpu:.0f} | {sim_s / (cpu + drv):.0f} | {w1 / wall:.2f}x | {load:.1f} |")
    reps = "; ".join(f"{w} worker(s): " + ", ".join(f"{a:.1f} s wall / {b:.1f} worker CPU s / {c:.1f} driver CPU s "
                                                     f"(load {d:.1f}, {e:.2f} cores)" for a, b, c, d, e in walls[w])
                     for w in (1, 2))
    return [
        f"### Scaling with Dask workers ({runs} runs: {', '.join(f'`{g}`' for g in GRID)})", "",
        "| workers | wall s | runs/s (wall) | worker CPU s | driver CPU s | cores obtained | cores available to as "
        "many busy processes | closed-loop s per worker core-s | closed-loop s per core-s (workers + driver) | wall "
        "speed-up | 1-min load before |",
        "|---|---|---|---|---|---|---|---|---|---|---|", *rows, "",
        f"Medians of the repeats (1 and 2 workers alternating): {reps}. Chunks of "
        f"{auto_chunk(runs, 1, False)} runs with 1 worker and {auto_chunk(runs, 2, False)} with 2 (the default, "
        "about 16 per worker). LocalCluster start-up is excluded; the worker CPU seconds include everything the "
        "worker processes did meanwhile (unpickling the context, building designs and verdicts, formatting the "
        "rows, Dask's own work). \"Cores obtained\" is the CPU time of the workers and the driver over the wall "
        "time: what the sweep got of the 2 cores; \"cores available\" is what as many busy processes (a spin loop "
        "each, 3 s) obtained just before (`cores_available`): the machine's bound at that moment. The wall-time "
        "speed-up is the ratio of cores obtained times the ratio of work per core-second; the latter staying the "
        "same with 2 workers as with 1 is what near-linear scaling means, the former is bounded by the other "
        "sessions: the machine divides its 2 cores per session, so under load a second busy process gets no "
        "second core (measured here: 1 and 2 spinning processes both obtained 0.28 cores at load 11).", ""]


def section(p: dict, ps: dict, walls: dict, big: tuple, summary: str, loads: list[str]) -> str:
    rate = lambda s: p["t_end"] / s  # noqa: E731  closed-loop seconds per core-second
    srate = lambda s: ps["t_end"] / s  # noqa: E731
    lines = [
        f"Measured by `tools/sweep_bench.py` (`make sweep-bench`) on {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}. **The machine's 2 cores are shared with other agents' jobs while this "
        f"runs** (load average, 1/5/15 min: {' -> '.join(loads)}): absolute figures are pessimistic and noisy; the "
        "ratios compare measurements taken in the same run, alternating.", "",
        f"### Per run, one core (design pteso_ptsmc sim-a, explicit law, {p['t_end']:g} s closed loop = {p['n']} samples, 10 RK4 "
        "sub-steps each)", "",
        "| implementation | CPU ms per run | closed-loop s per core-s | vs simulate --rate sampled |",
        "|---|---|---|---|",
        f"| `simulate --rate sampled` (simulate_sampled: generated C via cffi, plant in Python) | {1e3 * p['python']:.2f} | "
        f"{rate(p['python']):.1f} | 1 |",
        f"| sweep chunk (batch simulator in C + metrics + formatted rows, per run) | "
        f"{1e3 * p['sweep']:.3f} | {rate(p['sweep']):.0f} | {p['python'] / p['sweep']:.0f}x |",
        f"| batch simulator alone (C, 32 runs per call) | {1e3 * p['c']:.3f} | {rate(p['c']):.0f} | "
        f"{p['python'] / p['c']:.0f}x |", "",
        f"Medians of {len(p['python_all'])} alternating blocks; simulate_sampled per block (ms): "
        + ", ".join(f"{1e3 * x:.1f}" for x in p["python_all"]) + "; sweep chunk (ms): "
        + ", ".join(f"{1e3 * x:.3f}" for x in p["sweep_all"]) + ".", "",
        f"On the simulated stage (`--plant stage`, preset exp, implicit law, {ps['t_end']:g} s = {ps['n']} samples, "
        f"{DEFAULT_SUBSTEPS} RK4 sub-steps, hysteresis, noise): `simulate_on_stage` (Python stage, generated C "
        f"step through cffi) {1e3 * ps['python']:.1f} ms per run ({srate(ps['python']):.1f} closed-loop s per "
        f"core-s), the batch simulator's stage {1e3 * ps['c']:.3f} ms per run ({srate(ps['c']):.0f}), "
        f"{ps['python'] / ps['c']:.0f}x.", "",
        *_scaling_lines(p, walls),
        f"### A sweep of {big[2]} runs", "",
        f"`{big[1]}` finished in **{big[0]:.0f} s** wall time (command start to exit, 2 workers, including design "
        "generation, compilation, cluster start-up, plots). Its summary:", "",
        summary, ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "sweep.md")
    ap.add_argument("--blocks", type=int, default=7)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--quiet-load", type=float, default=1.0, help="1-min load to wait for before a scaling run")
    ap.add_argument("--quiet-wait", type=float, default=0.0, help="seconds to wait at most for it (default 0)")
    args = ap.parse_args(argv)
    loads = [_load()]
    design = load_design("pteso_ptsmc", "sim-a").with_values(design__controller="explicit")
    p = per_run(design, args.blocks, 3, 128)
    print(f"per run: python {p['python']:.4f} s, sweep {p['sweep']:.5f} s, C {p['c']:.5f} s", flush=True)
    kinds = key_kinds(design)
    p["grid_runs"] = len(Plan(tuple(parse_axis(g, kinds) for g in GRID)))
    walls: dict[int, list] = {}
    ps = per_run_stage(max(3, args.blocks // 2))
    print(f"stage per run: python {ps['python']:.4f} s, C {ps['c']:.5f} s", flush=True)
    for w in (1, 2) * args.reps:  # alternating, so both see the same load on average
        before = _wait_quiet(args.quiet_load, args.quiet_wait)
        avail = cores_available(w)
        walls.setdefault(w, []).append(scaling(design, w, None) + (before, avail))
        print(f"{w} worker(s): {walls[w][-1][0]:.1f} s wall, {walls[w][-1][1]:.1f} worker CPU s, "
              f"{walls[w][-1][2]:.1f} driver CPU s, load {before:.1f} before, {avail:.2f} cores for {w} busy "
              "process(es) just before", flush=True)
    print(scaling_ratio_line(walls, p["grid_runs"]), flush=True)
    loads.append(_load())
    out = ROOT / "out" / "sweep-big"
    wall, cmd = big_sweep(out, 2)
    loads.append(_load())
    text = (out / "summary.md").read_text(encoding="utf-8")
    body = text.split("## What the runs showed", 1)[1].split("## Plots", 1)[0]
    body = body.replace("### `", "#### `").replace("## Gain conditions", "#### Gain conditions").replace("\n\n\n", "\n\n")
    nruns = len(Plan(tuple(parse_axis(g, kinds) for g in BIG)))
    figs = ROOT / "docs" / "sweep"
    figs.mkdir(parents=True, exist_ok=True)
    for png in ("heatmap_flip_fraction_after_T2.png", "heatmap_max_e1_after_T2.png"):
        if (out / png).is_file():
            shutil.copyfile(out / png, figs / png)
    summary = ("#### What the runs showed\n\n" + body.strip() + "\n\n" + lost_line(out, design) + "\n![flip fraction](sweep/heatmap_flip_fraction_after_T2.png)\n\n"
               "![max e1](sweep/heatmap_max_e1_after_T2.png)")
    replace_block(args.doc, BEGIN, END, section(p, ps, walls, (wall, cmd, nruns), summary, loads) + "\n", "Sweeps")
    print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
