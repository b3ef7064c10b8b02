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
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a design-file key (e.g. controller.k0=3000, scenario.x0=[1.0, 0.0]; VALUE in TOML "
                        "syntax, a bare word as text); repeatable")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="sampled: set a run-time parameter (a member of the generated step's params struct, e.g. "
                        "controller.k0=3000) on the step generated for the design, as a sweep does (what was folded "
                        "at generation, such as the implicit law's Newton step count, stays); repeatable")
    p.add_argument("--true", metavar="a0=V,a1=V,b0=V",
                   help="sampled: the true plant's a0, a1, b0 where they differ from the controller's model (which "
                        "keeps the design's); d records the lumped disturbance the model sees, as in a sweep")
    p.add_argument("--noise-std", type=float, default=0.0, metavar="UM",
                   help="sampled: Gaussian noise on the measured position [um] (default 0), the batch simulator's "
                        "noise stream (as sim.noise_std in a sweep)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the noise stream (0 to 2**64 - 1; a sweep's run N uses the seed that "
                        "`pt-codegen sweep ... --rerun N` prints)")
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


def _assignments(texts: list[str], option: str) -> dict[str, object]:
    """``KEY=VALUE`` texts -> {section__key: value} (VALUE read as TOML, else as text)."""
    import tomllib

    over = {}
    for text in texts:
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep or key.count(".") != 1 or not key.replace(".", "").replace("_", "").isalnum():
            raise DesignError(f"{option} {shown(repr(text))}: expected KEY=VALUE with KEY a design-file key such as "
                              "controller.k0")
        try:
            over[key.replace(".", "__")] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            over[key.replace(".", "__")] = value.strip()
    return over


def _overrides(design, texts: list[str]):
    """The design with each ``--set KEY=VALUE`` applied."""
    over = _assignments(texts, "--set")
    return design.with_values("option --set", **over) if over else design


def _stepper(design, full, args: argparse.Namespace):
    """The step generated for ``design`` with the --param values set at run time (None without
    --param); ``full``: the design with them (which checks their ranges)."""
    over = _assignments(args.param, "--param")
    if not over:
        return None
    from pt_codegen.toolchain.steppers import make_stepper

    stepper = make_stepper(design, args.backend)
    members = {f["name"] for f in stepper.m["structs"]["params"]["fields"]}
    for k, v in over.items():
        name = k.split("__", 1)[1]
        if name not in members or k.startswith("design__"):
            raise DesignError(f"--param {k.replace('__', '.')}: not a run-time parameter of {design.name}'s step; "
                              f"allowed: {', '.join(sorted(members))} (give others with --set)")
        stepper.set_param(name, full.get(k.replace("__", ".")))
    return stepper


def _true_plant(design, text: str | None) -> dict[str, float] | None:
    """--true a0=V,a1=V,b0=V: the true plant's values (each checked as the design checks it)."""
    if text is None:
        return None
    out = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in ("a0", "a1", "b0"):
            raise DesignError(f"--true {shown(repr(text))}: expected a0=V,a1=V,b0=V (any of the three)")
        try:
            out[key] = float(value)
        except ValueError:
            raise DesignError(f"--true {shown(repr(text))}: {key} takes a number") from None
        design.with_values(f"option --true {key}", **{f"plant__{key}": out[key]})
    return out


def _noise(design, args: argparse.Namespace):
    """(std, z) of --noise-std/--seed: the batch simulator's noise stream (None without noise)."""
    if not (math.isfinite(args.noise_std) and args.noise_std >= 0):
        raise DesignError(f"--noise-std {args.noise_std!r}: out of range; allowed: >= 0 (um)")
    if not 0 <= args.seed <= 2**64 - 1:
        raise DesignError(f"--seed {args.seed}: out of range; allowed: 0 to 2**64 - 1")
    if args.noise_std == 0:
        return None
    from pt_codegen.sweep.csim import noise_stream

    return args.noise_std, noise_stream(design, args.seed, int(round(design.get("scenario.t_end") / design.Ts)))


def simulation(args: argparse.Namespace):
    """(design, run) of the options: the design they name, simulated as they say."""
    from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled

    design = load_from_args(args)
    if args.x0 is not None:
        design = design.with_values("option --x0", scenario__x0=list(args.x0))
    if args.t_end is not None:
        design = design.with_values("option --t-end", scenario__t_end=args.t_end)
    design = _overrides(design, args.set)
    if args.plot:
        _check_plot_path(args.plot)
    true = _true_plant(design, args.true)
    if args.rate == "continuous" and (true or args.noise_std or args.param):
        raise DesignError("--true, --noise-std and --param need --rate sampled")
    if args.rate == "continuous":
        return design, simulate_continuous(design)
    params = _assignments(args.param, "--param")
    full = design.with_values("option --param", **params) if params else design
    stepper = _stepper(design, full, args)
    return full, simulate_sampled(full, backend=args.backend, plant=true, noise=_noise(design, args), stepper=stepper)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.codegen.outdir import write_file
    from pt_codegen.analysis.plots import plot_runs

    design, r = simulation(args)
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
