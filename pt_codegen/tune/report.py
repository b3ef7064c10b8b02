"""The report of ``tune`` (<scheme>_<preset>.md): the objective, the search space, the conditions, start against tuned,
the convergence and the scoreboard of the tuned design."""
from __future__ import annotations

import math
from collections import Counter

from pt_codegen.design.design import Design
from pt_codegen.tune import feasible, objective, output, search, space
from pt_codegen.tune.search import Result, Trial


def _verdict_line(t: Trial | None) -> str:
    if t is None:
        return "none"
    if t.verdict.error:
        return f"refused ({t.verdict.error})"
    return "every checked row holds" if t.verdict.ok else "fails " + ", ".join(f"`{k}`" for k in t.verdict.failing)


def _failing_counts(result: Result) -> str:
    """'' or ' (row: count, ...)': how often each row failed among the infeasible candidates."""
    counts = Counter(k for t in result.trials for k in t.verdict.failing)
    refused = sum(bool(t.verdict.error) for t in result.trials)
    parts = [f"`{k}` {n}" for k, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]
    parts += [f"refused by the design's own checks {refused}"] if refused else []
    return f" (failing: {', '.join(parts)})" if parts else ""


def page(design: Design, meta: dict, dims: list, folded: list[str], result: Result, start: Trial,
         scoreboard_md: str | None) -> str:
    """The Markdown page (``meta``: plant, true, seed, budget, command, timing lines)."""
    best = result.best
    js, jb = start.score, (best.score if best else math.nan)
    ratio = f"{jb / js:.3g}" if best and math.isfinite(js) and js > 0 else "n/a"
    lines = [f"# Tuned gains: {design.name} ({design.scheme}, preset {design.preset})", "",
             f"`{meta['command']}`", "",
             f"Plant: {meta['plant']}; seed {meta['seed']}, budget {meta['budget']} candidates ({len(result.trials)} "
             f"evaluated{', interrupted by Ctrl-C: the best so far is kept' if result.interrupted else ''}); "
             f"sampler: Optuna TPE (multivariate, constant liar), {search.BATCH} candidates per batch, told in order.", "",
             "## Result", "",
             f"- start (the given gains): J = {output._g(js)} um (worst case `{start.worst or 'n/a'}`); conditions: "
             f"{_verdict_line(start)}",
             f"- tuned: J = {output._g(jb)} um (worst case `{best.worst if best else 'n/a'}`); conditions: "
             f"{_verdict_line(best)}; candidate {best.number if best else 'n/a'}",
             f"- tuned / start: {ratio}", "", *output.gains_table(dims, start, best), "",
             *output.cases_table(start, best), "",
             "sliding share: the share of the judged samples with abs(d - d_hat) >= the switching gain; rules: the "
             "verdict rules' violations summed (0: no rule of pt_codegen/sim/rules.py flags the case's run).", "",
             "## Objective", "", *objective.describe(design, meta["plant_key"],
                                                                                           meta["true"]), "",
             "## Search space", "", space.__doc__.strip().split("\n\n")[0].replace("\n", " "), "",
             "Held (folded into the generated code): " + (", ".join(f"`{k}`" for k in folded) or "none") + ".", "",
             "## Conditions", "", feasible.__doc__.strip().replace("\n", " ").split("Rows that need")[0].strip(), "",
             f"Infeasible candidates are penalised (told J = {feasible.INFEASIBLE:g} and a constraint graded by how far their "
             "rows fail, the sum of the failing rows' |log10(lhs / rhs)|) and "
             "never simulated or chosen.  "
             f"{sum(not t.verdict.ok for t in result.trials)} of {len(result.trials)} candidates were infeasible"
             f"{_failing_counts(result)}.", "",
             *output.conditions_table(start, best), "", "## Convergence", "", f"![convergence]({output.output_name(output.HISTORY_PNG, design)})",
             "", *meta["timing"], ""]
    lines += ["## Scoreboard of the tuned design", ""]
    lines += [scoreboard_md] if scoreboard_md else [meta.get("scoreboard_note", "not run"), ""]
    return "\n".join(lines)
