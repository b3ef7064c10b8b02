"""``pt-codegen simulate``: closed-loop simulation, metrics and plots."""
from __future__ import annotations

import argparse
import io
import json
import math
from pathlib import Path

from pt_codegen.core.spec import DesignError, shown
from pt_codegen.commands import add_design_args, load_from_args

#: What a null in the metrics JSON means (JSON has no NaN).
NULL_MEANS = "null: not defined for this run (e.g. max |e1| after T2 when the run ends before T2)"


def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X1,X2 (two numbers), got {text!r}") from None
    return a, b


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="closed-loop simulation of a design",
                       description="Simulate the closed loop in continuous time (fine-step RK4) or sampled at Ts "
                                   "(the generated step driving the continuous plant under zero-order hold).")
    add_design_args(p)
    p.add_argument("--x0", type=_pair, metavar="X1,X2", help="initial plant state [um, um/s] (sets scenario.x0)")
    p.add_argument("--rate", choices=("continuous", "sampled"), default="sampled")
    p.add_argument("--backend", choices=("c", "python"), default="c", help="sampled: generated C or Python reference")
    p.add_argument("--t-end", type=float, help="simulated time [s] (sets scenario.t_end; default: the preset's)")
    p.add_argument("--metrics-json", metavar="F", help="write the metrics to F (non-finite values as null)")
    p.add_argument("--plot", metavar="F.png", help="write a Figure-5-like plot (.png, .pdf, .svg...)")
    p.set_defaults(func=run)


def _check_plot_path(path: str) -> None:
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in kinds:
        raise DesignError(f"--plot '{shown(path, None)}': unknown image format {shown(repr('.' + ext))}; "
                          f"allowed: {', '.join('.' + k for k in sorted(kinds))}")


def metrics_document(design_name: str, label: str, metrics: dict[str, float]) -> str:
    """The metrics as JSON text: a non-finite value (an empty window) is written as null."""
    clean = {k: (v if math.isfinite(v) else None) for k, v in metrics.items()}
    doc = {"design": design_name, "run": label, "metrics": clean}
    if any(v is None for v in clean.values()):
        doc["null_means"] = NULL_MEANS
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def run(args: argparse.Namespace) -> int:
    from pt_codegen.codegen.outdir import write_file
    from pt_codegen.analysis.plots import plot_runs
    from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled

    design = load_from_args(args)
    if args.x0 is not None:
        design = design.with_values("option --x0", scenario__x0=list(args.x0))
    if args.t_end is not None:
        design = design.with_values("option --t-end", scenario__t_end=args.t_end)
    if args.plot:
        _check_plot_path(args.plot)
    if args.rate == "continuous":
        r = simulate_continuous(design)
    else:
        r = simulate_sampled(design, backend=args.backend)
    print(f"{design.name}: {r.label}, x0 = {tuple(design.get('scenario.x0'))}")
    for k, v in r.metrics.items():
        print(f"  {k:<26} {v:.6g}")
    if args.metrics_json:
        write_file(args.metrics_json, metrics_document(design.name, r.label, r.metrics))
    if args.plot:
        buf = io.BytesIO()
        plot_runs([r], design, buf, fmt=Path(args.plot).suffix.lower().lstrip("."))
        write_file(args.plot, buf.getvalue())
        print(f"wrote {args.plot}")
    return 0
