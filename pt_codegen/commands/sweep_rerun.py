"""``pt-codegen sweep DESIGN --out DIR --rerun RUN``: one row of a finished sweep as a
``pt-codegen simulate`` command, printed and replayed, its metrics compared with the row's.

The command is built from the folder's record (``sweep.json``: the preset, design file and
options, the grid or Monte Carlo draws) and run RUN's values: swept run-time parameters as
``--param`` (set on the step generated for the base design, as the sweep sets them), other design
keys as ``--set``,
true-plant keys as ``--true``, ``sim.noise_std`` as ``--noise-std`` with the run's noise seed as
``--seed``.  The replay parses that very command line with the CLI's parser and runs
``simulate``'s own code (:func:`pt_codegen.commands.simulate.simulation`); the sweep's metrics
(:func:`pt_codegen.sweep.outcome.run_metrics`) of its trace are compared with the row's,
each for equality of the doubles.  Exit 0: every metric equal; 1: one differs (named).
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

from pt_codegen.core.spec import DesignError, shown

#: The metrics compared (not bad_status_samples: simulate does not keep the step's statuses).
COMPARED = ("max_e1_after_T2", "max_dtilde_after_T1", "flip_fraction_after_T2", "tv_u_after_T2", "u_peak", "diverged")
_BASE_OPTIONS = ("discretization", "controller", "delay", "precision")


def _value(v) -> str:
    """A value as --set writes it (TOML: a float as its repr, a word as itself)."""
    return repr(float(v)) if isinstance(v, float) else str(v)


def command(record: dict, plan, base, run: int, classes: dict[str, str]) -> list[str]:
    """The simulate argv (without ``pt-codegen``) that repeats run ``run`` of the recorded sweep
    (``classes``: each swept key's class, :func:`pt_codegen.sweep.plan.classify`)."""
    o = record["options"]
    if o.get("plant", "model") != "model":
        raise DesignError("--rerun: a sweep on the simulated stage (--plant stage) is not expressible as `simulate`; "
                          "pt_codegen.sim.experiment.simulate_on_stage replays it")
    if o.get("substeps") not in (None, 10):
        raise DesignError(f"--rerun: the sweep used --substeps {o['substeps']}; simulate integrates with 10")
    argv = ["simulate", o["design"], "--preset", o["preset"], "--rate", "sampled"]
    if o.get("design_file"):
        argv += ["--design-file", o["design_file"][0]]
    for k in _BASE_OPTIONS:
        if o.get(k):
            argv += [f"--{k}", o[k]]
    point = plan.point(run)
    true, x0 = [], list(base.get("scenario.x0"))
    for key, v in point.items():
        if key == "sim.noise_std":
            argv += ["--noise-std", _value(v), "--seed", str(plan.noise_seed(run))]
        elif key in ("plant.a0", "plant.a1", "plant.b0") and not o.get("retune"):
            true.append(f"{key[6:]}={_value(v)}")
        elif key in ("scenario.x0.1", "scenario.x0.2"):
            x0[int(key[-1]) - 1] = v
        elif classes[key] == "param":  # set at run time on the base design's step, as the sweep does
            argv += ["--param", f"{key}={_value(v)}"]
        else:
            argv += ["--set", f"{key}={_value(v)}"]
    if x0 != list(base.get("scenario.x0")):
        argv += ["--set", f"scenario.x0=[{_value(float(x0[0]))}, {_value(float(x0[1]))}]"]
    if true:
        argv += ["--true", ",".join(true)]
    return argv


def _classes(base, plan, retune: bool) -> dict[str, str]:
    from pt_codegen.toolchain.build import load_manifest
    from pt_codegen.toolchain.steppers import generated_dir_for
    from pt_codegen.sweep.plan import classify

    runtime = {f["name"] for f in load_manifest(generated_dir_for(base))["structs"]["params"]["fields"]}
    return {k: classify(k, runtime, retune) for k in plan.keys}


def _row(out: Path, run: int) -> dict:
    import pyarrow.parquet as pq

    path = out / "results.parquet"
    try:
        table = pq.read_table(path, filters=[("run", "==", run)])
    except (OSError, ValueError) as exc:
        raise DesignError(f"--rerun: '{shown(path, None)}' cannot be read ({shown(exc)})") from None
    if table.num_rows != 1:
        raise DesignError(f"--rerun {run}: '{shown(path, None)}' holds no row of run {run}")
    row = {k: v[0] for k, v in table.to_pydict().items()}
    from pt_codegen.sweep.rows import ran

    if not ran(row.get("error") or ""):
        raise DesignError(f"--rerun {run}: the sweep did not run it ({shown(row['error'])})")
    return row


def rerun(args: argparse.Namespace) -> int:
    """Print run ``args.rerun``'s simulate command, replay it, compare its metrics with the row."""
    from pt_codegen.commands import load_from_args, simulate
    from pt_codegen.commands.simulate import simulation
    from pt_codegen.commands.sweep import _plan
    from pt_codegen.model.schemes import get_scheme
    from pt_codegen.sweep import store
    from pt_codegen.sweep.outcome import run_metrics, run_trace

    out = Path(args.out)
    record = store.read_record(out)
    if record is None:
        raise DesignError(f"--rerun: '{shown(out, None)}' holds no sweep record ({store.RECORD})")
    rec = argparse.Namespace(**{**record["options"], "design_file": (record["options"].get("design_file") or [None])[0]})
    base = load_from_args(rec)
    plan = _plan(rec, base)
    if not 0 <= args.rerun < len(plan):
        raise DesignError(f"--rerun {args.rerun}: out of range; allowed: 0 to {len(plan) - 1} (the sweep's runs)")
    row = _row(out, args.rerun)
    argv = command(record, plan, base, args.rerun, _classes(base, plan, bool(rec.retune)))
    print("pt-codegen " + shlex.join(argv))
    parser = argparse.ArgumentParser(prog="pt-codegen")
    simulate.add_parser(parser.add_subparsers(dest="command"))  # the CLI's own simulate options
    design, r = simulation(parser.parse_args(argv))
    t1, t2 = get_scheme(design.scheme).metric_times(design)
    got = run_metrics(run_trace(r)[0], t1, t2, False)
    bad = [k for k in COMPARED if not (got[k] == row[k] or (isinstance(got[k], float) and math.isnan(got[k])
                                                            and isinstance(row[k], float) and math.isnan(row[k])))]
    for k in COMPARED:
        print(f"  {k:<24} row {row[k]!r:<24} simulate {got[k]!r}{'  DIFFERS' if k in bad else ''}")
    if bad:
        print(f"pt-codegen: error: run {args.rerun}: {', '.join(bad)} differ(s) from the row", file=sys.stderr)
        return 1
    print(f"run {args.rerun}: every compared metric equals the row's, bit for bit")
    return 0
