"""Every row of a sweep re-runnable from the CLI: five random rows of a true-plant, noisy Monte
Carlo, run again by the `pt-codegen simulate` command that `sweep --rerun` prints, give the row's
metrics bit for bit; a plant written with 15 digits or another noise seed is caught."""
from __future__ import annotations

import json
import shlex

import numpy as np
import pandas as pd
import pytest

from conftest import require_compiler
from pt_codegen.cli import main

MC = ["sweep", "pteso_ptsmc", "--preset", "sim-a", "--quiet", "--no-plots", "--conditions", "none", "--workers", "1",
      "--grid", "plant.a0=2.56e6:3.85e6", "--grid", "plant.a1=1900:2850", "--grid", "plant.b0=4.2e7:6.3e7",
      "--grid", "controller.k0=3e2:3e4:log", "--grid", "sim.noise_std=0:0.01", "--samples", "40", "--seed", "11"]
#: simulate's metrics JSON name of each sweep column it also holds
SAME = {"max_e1_after_T2": "max_abs_e1_after_T2", "max_dtilde_after_T1": "max_abs_dtilde_after_T1", "u_peak": "u_peak"}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    require_compiler("gcc")
    out = tmp_path_factory.mktemp("mc") / "s"
    assert main([*MC, "--out", str(out)]) == 0
    return out, pd.read_parquet(out / "results.parquet")


def _printed(capsys, out, run) -> tuple[int, list[str], str]:
    rc = main(["sweep", "pteso_ptsmc", "--out", str(out), "--rerun", str(run)])
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.startswith("pt-codegen simulate "))
    return rc, shlex.split(line)[1:], text


def test_five_random_rows_bit_for_bit_from_the_cli(swept, capsys, tmp_path):
    """The rows differ from the model in a0, a1, b0 (full 17-digit doubles) and carry noise: the
    printed command, run as a user would (--metrics-json), gives the row's max |e1| after T2,
    max |d~| after T1 and u peak as the same doubles; --rerun compares every metric itself."""
    out, df = swept
    assert (df["sim.noise_std"] > 0).all() and df["plant.a0"].nunique() == 40
    for run in np.random.default_rng(23).choice(len(df), 5, replace=False):
        rc, argv, text = _printed(capsys, out, int(run))
        assert rc == 0 and "bit for bit" in text, text
        assert "--true" in argv and "--noise-std" in argv and "--seed" in argv
        js = tmp_path / f"m{run}.json"
        assert main([*argv, "--metrics-json", str(js)]) == 0
        got = json.loads(js.read_text())["metrics"]
        row = df[df["run"] == run].iloc[0]
        for col, name in SAME.items():
            assert got[name] == row[col], (run, col, got[name], row[col])


def test_planted_defects_are_caught(swept, capsys, monkeypatch):
    """Two defects the comparison catches: the true plant printed with SymPy's 15 significant
    digits (the bug this fixed: 1e-13-relative differences in the metrics), and the noise stream
    of a neighbouring seed."""
    from sympy.printing.pycode import PythonCodePrinter

    from pt_codegen.commands import simulate as simulate_cmd
    from pt_codegen.sim import simulate as sim_mod

    out, df = swept
    monkeypatch.setattr(sim_mod._ExactPrinter, "_print_Float", PythonCodePrinter._print_Float)
    rcs = [_printed(capsys, out, run)[0] for run in range(5)]
    assert 1 in rcs, rcs
    monkeypatch.undo()
    real = simulate_cmd._noise
    monkeypatch.setattr(simulate_cmd, "_noise", lambda design, args: real(design, type(args)(
        **{**vars(args), "seed": args.seed + 1})))
    rc, _, text = _printed(capsys, out, 0)
    assert rc == 1 and "DIFFERS" in text


def test_simulate_refuses_bad_true_plant_and_noise(capsys):
    for args, says in ((["--true", "a9=1"], "--true"), (["--true", "a0=-1"], "plant.a0"),
                       (["--noise-std", "nan"], "--noise-std"), (["--noise-std", "0.1", "--seed", "-1"], "--seed"),
                       (["--set", "controller.k0"], "--set"), (["--rate", "continuous", "--true", "a0=3e6"], "--rate sampled")):
        rc = main(["simulate", "pteso_ptsmc", "--preset", "sim-a", *args])
        err = capsys.readouterr().err
        assert rc == 2 and says in err and "Traceback" not in err, (args, err)
