"""One chunk of a sweep, as a Dask task: runs start..stop-1 through the batch simulator.

Everything a task needs travels in one :class:`Context` (scattered to every worker once): the base
design, the plan, the generated sources of every build.  A worker process builds (or finds) each
simulator once and keeps it, with the signal tables and the conditions' verdicts, for the tasks
that follow.
"""
from __future__ import annotations

import functools
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pt_codegen.design.design import Design
from pt_codegen.model.schemes import get_scheme
from pt_codegen.core.spec import DesignError
from pt_codegen.sweep import cstage
from pt_codegen.sweep.csim import BatchSim, Sources, signal_tables
from pt_codegen.sweep.outcome import METRICS, Verdicts, batch_metrics
from pt_codegen.sweep.rows import chunk_rows
from pt_codegen.sweep.plan import TRUE_PLANT, Plan, classify, design_overrides


@dataclass(frozen=True)
class Context:
    """What every chunk of one sweep shares."""

    base: Design
    plan: Plan
    retune: bool
    runtime: frozenset[str]  # members of the step's params struct
    builds: dict[tuple, Sources]  # build-key values -> generated sources
    substeps: int = 10
    conditions: str = "all"  # all, closed or none (outcome.Verdicts)
    verdicts: Verdicts | None = None  # made by the driver (its rows and closed forms)
    traces: bool = False
    classes: dict[str, str] = field(default_factory=dict)
    plant: str = "model"  # model: the plant (2); stage: the simulated stage of pt_codegen.model.stage

    @staticmethod
    def classes_of(plan: Plan, runtime: frozenset[str], retune: bool) -> dict[str, str]:
        return {k: classify(k, set(runtime), retune) for k in plan.keys}

    @functools.cached_property
    def base_key(self) -> str:
        """The base design's identity: the worker's caches of designs and signal tables are keyed
        by it too, so a process that runs several sweeps (the robustness scoreboard) never takes
        one base design's runs for another's."""
        return repr((self.base.scheme, self.base.preset, sorted((k, repr(v)) for k, v in self.base.values.items())))

    def build_key(self, point: dict) -> tuple:
        return tuple((k, point[k]) for k in self.plan.keys if self.classes[k] == "build")


#: Runs per call of the simulator (their traces, 32 x 3000 x 8 doubles at most, stay in cache).
BATCH = 32
_SIMS: dict[str, BatchSim] = {}
_TABLES: OrderedDict = OrderedDict()
_DESIGNS: OrderedDict = OrderedDict()
_VERDICTS: dict[tuple, Verdicts] = {}


def _lru(cache: OrderedDict, key, make, size: int):
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    cache[key] = value = make()
    if len(cache) > size:
        cache.popitem(last=False)
    return value


def _sim(src: Sources) -> BatchSim:
    if src.key not in _SIMS:
        _SIMS[src.key] = BatchSim(src)
    return _SIMS[src.key]


def _verdicts(ctx: Context) -> Verdicts:
    """The context's own verdicts (made by the driver for its builds; one object per worker, its
    caches kept across chunks), else those of the base design, made once per process."""
    if ctx.verdicts is not None:
        return ctx.verdicts
    key = (ctx.base.scheme, ctx.base.preset, repr(sorted(ctx.base.values.items())), ctx.conditions)
    if key not in _VERDICTS:
        _VERDICTS.clear()
        _VERDICTS[key] = Verdicts({(): ctx.base}, ctx.conditions)
    return _VERDICTS[key]


@dataclass
class _Run:
    index: int
    point: dict
    design: Design | None
    error: str = ""


def _prepare(ctx: Context, i: int) -> _Run:
    point = ctx.plan.point(i)
    over = design_overrides(point, ctx.base, ctx.retune)
    key = (ctx.base_key,) + tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in over.items()))
    try:
        design = _lru(_DESIGNS, key, lambda: ctx.base.with_values(**over), 4096)
    except DesignError as exc:  # e.g. an infeasible combination of folded keys: this run is marked, the rest goes on
        return _Run(i, point, None, str(exc).replace("<override>: ", ""))
    return _Run(i, point, design)


def _inputs(ctx: Context, r: _Run) -> tuple[dict, dict, float, float, int]:
    d = r.design
    params = {k.split(".", 1)[1]: v for k, v in r.point.items() if ctx.classes[k] == "param"}
    scen = {k.split(".")[1]: r.point.get(k, d.get(k)) for k in TRUE_PLANT}
    scen.update({"d" + k.split(".")[1]: scen[k.split(".")[1]] - d.get(k) for k in TRUE_PLANT})
    scen["x1_0"], scen["x2_0"] = (float(x) for x in d.get("scenario.x0"))
    scen["noise_std"] = float(r.point.get("sim.noise_std", 0.0))
    t_obs, t_ctrl = get_scheme(d.scheme).metric_times(d)
    n = int(round(d.get("scenario.t_end") / d.Ts))
    return params, scen, t_obs, t_ctrl, n


def _signal_key(ctx: Context, r: _Run) -> tuple:
    sig = tuple((k, v) for k, v in r.point.items() if ctx.classes[k] == "signal")
    return (ctx.base_key,) + ctx.build_key(r.point) + sig


def _stages(ctx: Context, runs: list[_Run], members: list[int], ins: list) -> tuple[list, list[int], str]:
    """The simulated stage of each run (its true plant and stage keys), the noise seeds, and
    why a run's stage values are refused ('' when none is)."""
    stages, seeds = [], []
    for j, x in zip(members, ins):
        over = {k[len("stage."):]: v for k, v in runs[j].point.items() if ctx.classes[k] == "stage"}
        true = {k: x[1][k] for k in ("a0", "a1", "b0")}
        stages.append(cstage.stage_for(runs[j].design, true, over, ctx.substeps))
        seeds.append(ctx.plan.noise_seed(runs[j].index))
    return stages, seeds, next((w for w in map(cstage.stage_problem, stages) if w), "")


def _simulate(ctx: Context, runs: list[_Run], members: list[int], key: tuple, noisy: bool, res: dict,
              traces: dict) -> None:
    """Runs ``members`` (sharing their signals and build) through the simulator, into ``res``."""
    first = runs[members[0]]
    sim = _sim(ctx.builds[ctx.build_key(first.point)])
    ins = [_inputs(ctx, runs[j]) for j in members]
    n = ins[0][4]
    tables = _lru(_TABLES, key + (n, ctx.substeps), lambda: signal_tables(first.design, n, ctx.substeps), 8)
    if ctx.plant == "stage":
        stages, seeds, why = _stages(ctx, runs, members, ins)
        if why:  # a range of stage keys crossed (v_min >= v_max): those runs are refused one by one
            good = [j for j, st in zip(members, stages) if not cstage.stage_problem(st)]
            for j, st in zip(members, stages):
                runs[j].error = cstage.stage_problem(st)
            if good:
                _simulate(ctx, runs, good, key, noisy, res, traces)
            return
        structs = [cstage.struct_values(st, (x[1]["x1_0"], x[1]["x2_0"])) for st, x in zip(stages, ins)]
        trace, done = sim.stage_batch([x[0] for x in ins], structs,
                                      cstage.noise_table(stages, seeds, n), tables[0], n, ctx.substeps)
    else:
        trace, done = sim.batch([x[0] for x in ins], [x[1] for x in ins],
                                [ctx.plan.noise_seed(runs[j].index) if noisy else 0 for j in members], tables, n,
                                ctx.substeps)
    got = batch_metrics(trace, done, np.array([x[2] for x in ins]), np.array([x[3] for x in ins]))
    for name, values in got.items():
        res[name][members] = values
    if ctx.traces:
        for j, tr, dn in zip(members, trace, done):
            traces[runs[j].index] = tr[:dn].copy()


#: Test hook: ``RUN[:N:DIR]`` makes the chunk holding run RUN raise, on its first N attempts
#: (each attempt leaves a file in DIR), else always.
FAIL_HOOK = "PT_CODEGEN_SWEEP_FAIL"


def _planted_failure(start: int, stop: int) -> None:
    spec = os.environ.get(FAIL_HOOK)
    if not spec:
        return
    run, *rest = spec.split(":", 2)
    if not start <= int(run) < stop:
        return
    if rest:
        fd, _ = tempfile.mkstemp(prefix=f"attempt_{start}_", dir=rest[1])
        os.close(fd)
        if len(list(Path(rest[1]).glob(f"attempt_{start}_*"))) > int(rest[0]):
            return
    raise RuntimeError(f"planted failure of the chunk holding run {run} ({FAIL_HOOK})")


def _columns(ctx: Context, runs: list[_Run], start: int, stop: int, res: dict) -> dict[str, object]:
    """A chunk's columns in file order: run, the swept keys, the metrics, the verdicts, error."""
    cols: dict[str, object] = {"run": np.arange(start, stop, dtype=np.int64)}
    for k in ctx.plan.keys:
        cols[k] = [r.point[k] for r in runs]
    cols.update(res)
    if ctx.conditions != "none":
        ver = _verdicts(ctx)
        per = [ver(r.design, ctx.build_key(r.point), r.point) if r.design is not None else {} for r in runs]
        for k in ver.keys:
            cols["holds:" + k] = [p.get(k) for p in per]
    cols["error"] = [r.error for r in runs]
    return cols


def _empty_metrics(m: int) -> dict[str, np.ndarray]:
    res = {name: np.full(m, np.nan) for name in METRICS}
    res["bad_status_samples"] = np.full(m, -1, dtype=np.int64)
    res["diverged"] = np.zeros(m, dtype=bool)
    return res


def failed_chunk(ctx: Context, start: int, stop: int, reason: str) -> dict:
    """The rows of a chunk that failed on its workers: the swept values, no figures, ``reason``
    in ``error`` (the driver makes them; as :func:`run_chunk` returns them)."""
    runs = [_Run(i, ctx.plan.point(i), None, reason) for i in range(start, stop)]
    cols = _columns(ctx, runs, start, stop, _empty_metrics(stop - start))
    table, csv = chunk_rows(cols)
    return {"columns": cols, "table": table, "csv": csv, "traces": None}


def run_chunk(ctx: Context, start: int, stop: int) -> dict:
    """Runs start..stop-1: {'columns': {name: values}, 'table': the rows as an Arrow table, 'csv':
    the same as CSV text (header first), 'traces': {...} or None}."""
    _planted_failure(start, stop)
    runs = [_prepare(ctx, i) for i in range(start, stop)]
    res = _empty_metrics(len(runs))
    traces: dict[int, np.ndarray] = {}
    groups: dict[tuple, list[int]] = {}
    for j, r in enumerate(runs):
        if r.design is not None:
            groups.setdefault(_signal_key(ctx, r), []).append(j)
    noisy = "sim.noise_std" in ctx.plan.keys
    for key, group in groups.items():
        for b in range(0, len(group), BATCH):
            _simulate(ctx, runs, group[b:b + BATCH], key, noisy, res, traces)
    cols = _columns(ctx, runs, start, stop, res)
    table, csv = chunk_rows(cols)
    return {"columns": cols, "table": table, "csv": csv, "traces": traces if ctx.traces else None}
