"""A batch of candidates as one plan of the sweep engine: candidates x cases closed loops.

Run i of a batch is candidate i // C on case i % C (C cases, :mod:`.objective`): a
:class:`CandidatePlan` is the sweep's :class:`~pt_codegen.sweep.plan.Plan` over an explicit list of
points, each point the candidate's gains (run-time members of the step: one build serves all)
and the case's true plant and noise.  The noise seed of a run is its case's, so every candidate
meets the same noise.  The runs go through :func:`pt_codegen.sweep.worker.run_chunk`, in this
process or in chunks on Dask (``--workers``/``--scheduler``); the results are put back in run
order, so they do not depend on which worker finished first.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pt_codegen.design.design import Design
from pt_codegen.sweep.engine import make_context
from pt_codegen.sweep.plan import Axis, Plan
from pt_codegen.sweep.worker import Context, run_chunk
from pt_codegen.tune import objective
from pt_codegen.tune.objective import TuneCase

#: Runs per Dask task.
CHUNK = 64


@dataclass(frozen=True)
class CandidatePlan(Plan):
    """Explicit points (candidate x case); noise seeds by case."""

    points: tuple = ()  # tuple of dicts, run order
    seeds: tuple = ()  # noise seed of each run

    def __len__(self) -> int:
        return len(self.points)

    def point(self, i: int) -> dict:
        return dict(self.points[i])

    def noise_seed(self, i: int) -> int:
        return int(self.seeds[i])


def plan_for(keys: tuple[str, ...], candidates: list[dict], cases: list[TuneCase]) -> CandidatePlan:
    """The plan of ``candidates`` (``section.key`` -> value, every key of ``keys``) x ``cases``."""
    points, seeds = [], []
    for cand in candidates:
        for c in cases:
            points.append({**{k: float(cand[k]) for k in keys}, **c.values})
            seeds.append(c.seed)
    all_keys = tuple(keys) + tuple(cases[0].values)
    axes = tuple(Axis(k, tuple(sorted({p[k] for p in points}))) for k in all_keys) if points else ()
    return CandidatePlan(axes, None, 0, tuple(points), tuple(seeds))


class Evaluator:
    """Runs candidates on the cases of ``design`` (one build, made once)."""

    def __init__(self, design: Design, keys: tuple[str, ...], cases: list[TuneCase], plant: str = "model",
                 client=None) -> None:
        self.design, self.keys, self.cases, self.client = design, keys, cases, client
        start = {k: design.get(k) for k in keys}
        self.ctx: Context = make_context(design, plan_for(keys, [start], cases), False, None, "none", True, plant)
        self.windows = objective.windows(design)

    def _columns(self, ctx: Context) -> list[dict]:
        n = len(ctx.plan)
        spans = [(s, min(s + CHUNK, n)) for s in range(0, n, CHUNK)]
        if self.client is None:
            return [run_chunk(ctx, s, e) for s, e in spans]
        ctx_f = self.client.scatter(ctx, broadcast=True)
        futures = [self.client.submit(run_chunk, ctx_f, s, e, pure=False, retries=2) for s, e in spans]
        return self.client.gather(futures)  # in submission order

    def run(self, designs: list[Design], candidates: list[dict]) -> list[dict[str, dict[str, float]]]:
        """Per candidate: case id -> figures (:func:`.objective.figures`), judged on ``designs``' limits."""
        if not candidates:
            return []
        ctx = dataclasses.replace(self.ctx, plan=plan_for(self.keys, candidates, self.cases))
        parts = self._columns(ctx)
        traces: dict[int, np.ndarray] = {}
        diverged = np.concatenate([np.asarray(p["columns"]["diverged"], dtype=bool) for p in parts])
        errors = [e for p in parts for e in p["columns"]["error"]]
        for p in parts:
            traces.update(p["traces"] or {})
        out = []
        nc = len(self.cases)
        for j, design in enumerate(designs):
            per = {}
            for c, case in enumerate(self.cases):
                i = j * nc + c
                tr = traces.get(i)
                if errors[i] or tr is None or not len(tr):
                    per[case.id] = {"e1": float("nan"), "tv": float("nan"), "sat": 1.0, "flip": float("nan"),
                                    "diverged": 1.0}
                else:
                    per[case.id] = objective.figures(tr, bool(diverged[i]), design, self.windows)
            out.append(per)
        return out
