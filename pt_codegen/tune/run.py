"""One ``tune`` run, from a loaded design and its options to the files in its output folder."""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from pt_codegen.core.spec import DesignError
from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.tune import feasible, objective, output, report
from pt_codegen.tune.evaluate import Evaluator
from pt_codegen.tune.search import Result, Trial, search
from pt_codegen.tune.space import SPAN, search_space

#: Exit status of an interrupted run (the best point so far written).
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Options:
    """What the command line chose."""

    plant: str
    true: dict[str, float] | None
    budget: int
    seed: int
    times: bool
    workers: int | None
    scheduler: str | None
    scoreboard: bool
    progress: bool
    command: str
    require: tuple[str, ...] = ()
    span: float = SPAN


def _client(opts: Options):
    if opts.workers is None and opts.scheduler is None:
        return None, None
    from pt_codegen.sweep.cluster import _client as start

    return start(opts.workers, opts.scheduler, 10.0)


def _search(design: Design, opts: Options) -> tuple[list, list[str], Result, Trial]:
    dims, folded = search_space(design, opts.times, opts.span)
    if not dims:
        raise DesignError(f"tune {design.scheme}: no run-time gain to search (held: {', '.join(folded) or 'none'})")
    cases = objective.cases(design, opts.plant, opts.true)
    client, cluster = _client(opts)
    try:
        ev = Evaluator(design, tuple(d.key for d in dims), cases, opts.plant, client)
        prog = build_step(design)
        result = search(design, dims, ev, prog, opts.budget, opts.seed, opts.progress, opts.require)
    finally:
        if client is not None:
            from pt_codegen.sweep.cluster import _shutdown

            _shutdown(client, cluster)
    start = result.trials[0] if result.trials else Trial(0, {d.key: d.start for d in dims}, feasible.Verdict({}, ()))
    start.verdict = feasible.check(design, start.values, prog, True, opts.require)  # every row, for the report
    return dims, folded, result, start


def _scoreboard(out, tuned: Design) -> str:
    from pt_codegen.sweep import scoreboard_report as rep
    from pt_codegen.sweep.scoreboard import scoreboard

    cases = scoreboard(tuned)
    images = rep.plots(cases)
    rows = rep.rows(cases, tuned.scheme, tuned.preset)
    meta = {"design": tuned.name, "scheme": tuned.scheme, "preset": tuned.preset, "Ts": tuned.Ts,
            "controller": tuned.controller, "delay": tuned.delay, "files": sorted([rep.JSON_NAME, *images])}
    folder = output.output_name(output.SCOREBOARD_DIR, tuned)
    for name, data in images.items():
        out.write_bytes(f"{folder}/{name}", data)
    out.write_text(f"{folder}/{rep.JSON_NAME}", rep.document(meta, rows))
    return rep.page(meta, rows, sorted(images), prefix=f"{folder}/", level=3)


def _timing(result: Result) -> list[str]:
    rate = result.runs / result.sim_s if result.sim_s > 0 else math.nan
    return [f"Wall time of the search {result.wall_s:.1f} s: conditions {result.check_s:.1f} s, closed loops "
            f"{result.sim_s:.1f} s ({result.runs} runs, {rate:.0f} runs/s)."]


def tune_into(out, design: Design, opts: Options) -> int:
    """Search, then write <scheme>_<preset>.toml, its report (.md), convergence plot and scoreboard into ``out``."""
    dims, folded, result, start = _search(design, opts)
    best = result.best
    tuned = feasible.candidate(design, best.values) if best else None
    note = "not run: " + ("--no-scoreboard" if not opts.scoreboard else "interrupted" if result.interrupted
                          else "no feasible candidate")
    name = output.design_file_name(design)
    if tuned is not None:  # first: a Ctrl-C during the scoreboard keeps it
        out.write_text(name, output.design_file(tuned, [
            f"pt-codegen tune: {design.scheme} preset {design.preset}, plant {opts.plant}, seed {opts.seed}, "
            f"budget {opts.budget}: candidate {best.number}, J = {best.score!r} um",
            f"load with: pt-codegen generate {design.scheme} --preset {design.preset} --design-file {name}"]))
    report_name, history = output.output_name(output.REPORT, design), output.output_name(output.HISTORY_PNG, design)
    out.write_bytes(history, output.convergence_png(result, start.score))
    board = _scoreboard(out, tuned) if tuned is not None and opts.scoreboard and not result.interrupted else None
    plant = "simulated stage" if opts.plant == "stage" else "model plant (2)"
    meta = {"command": opts.command, "plant": plant, "plant_key": opts.plant, "true": opts.true, "seed": opts.seed,
            "budget": opts.budget, "timing": _timing(result), "scoreboard_note": note}
    out.write_text(report_name, report.page(design, meta, dims, folded, result, start, board))
    print(f"{design.name}: start J = {output._g(start.score)} um ({'feasible' if start.verdict.ok else 'infeasible'}), "
          f"tuned J = {output._g(best.score) if best else 'none feasible'} um after {len(result.trials)} candidates"
          f"{' (interrupted)' if result.interrupted else ''}; wrote {report_name}"
          f"{', ' + name if tuned else ''}, {history}", file=sys.stderr)
    if result.interrupted:
        return EXIT_INTERRUPTED
    return 0 if best else 1
