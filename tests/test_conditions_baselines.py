"""Gain conditions of the two baselines (pt_codegen.analysis.conditions.spteso_ptnsmc / fteso_csmc)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from pt_codegen.analysis.conditions import check_design
from pt_codegen.analysis.conditions.baseline_smc import sliding_identity
from pt_codegen.analysis.conditions.model import FAILS, HOLDS, UNCHECKED
from pt_codegen.analysis.conditions.observed import Observations
from pt_codegen.analysis.conditions import fteso_csmc as fc, spteso_ptnsmc as sc
from pt_codegen.design.design import load_design
from pt_codegen.model.schemes import fteso_csmc, spteso_ptnsmc
from pt_codegen.core.spec import DesignError

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("label,branch", sc.PHASES)
def test_ptnsmc_sliding_identity(label, branch):
    """d/dt s_p along the plant with the scheme's u_raw minus (dtilde - k3*Theta*s_p - k4*sign(s_p))
    simplifies to exactly 0 (symbolic, no tolerance) in every phase of Theta."""
    ident = sliding_identity(spteso_ptnsmc, label, branch, sc.paper_sliding)
    assert ident.difference == 0


def test_csmc_sliding_identity_and_estimated_residual():
    """(43) holds exactly with measured velocity; with v = xh2 the residual is nonzero and its
    x2tilde coefficient is cc + k5 - a1 (compared symbolically)."""
    assert sliding_identity(fteso_csmc, "all", None, fc.paper_sliding).holds
    est = sliding_identity(fteso_csmc, "all", None, fc.paper_sliding, estimated=True)
    assert not est.holds
    P = fteso_csmc.symbols()
    from pt_codegen.analysis.conditions._baseline_rows import linear_residual_coefficient
    assert sp.simplify(linear_residual_coefficient(est) - (P.cc + P.k5 - P.a1)) == 0


def _obs(design, dtilde: np.ndarray, t: np.ndarray, T1: float, T2: float) -> Observations:
    z = np.zeros_like(t)
    return Observations("synthetic", "sampled", t, z, z, z, z, dtilde, z, None, T1, T2)


def _row(rows, key):
    return next(r for r in rows if r.key == key)


@pytest.mark.parametrize("mod,scheme,preset,gain", [(sc, "spteso_ptnsmc", "sim-a", "k4"), (fc, "fteso_csmc", "exp", "k6")])
def test_reaching_rows(mod, scheme, preset, gain):
    """Without observations the k rows cannot be checked; with a synthetic d~ that is 10*k before
    T1 and 0.5*k after, the 'after T1' row holds and the 'all t' row fails (exact comparisons of
    the made-up values against the design's gain)."""
    d = load_design(scheme, preset)
    rows = mod.conditions(d, [], full=False)
    assert {_row(rows, f"controller.{gain}_after_T1").status, _row(rows, f"controller.{gain}_all").status} == {UNCHECKED}
    k = d.param(gain)
    t = np.linspace(0, 0.2, 2001)
    T1 = 0.05
    dt = np.where(t < T1, 10 * k, 0.5 * k)
    rows = mod.conditions(d, [_obs(d, dt, t, T1, 0.1)], full=False)
    assert _row(rows, f"controller.{gain}_after_T1.sampled").status == HOLDS
    assert _row(rows, f"controller.{gain}_all.sampled").status == FAILS
    rows = mod.conditions(d, [_obs(d, 1.5 * k * np.ones_like(t), t, T1, 0.1)], full=False)
    assert _row(rows, f"controller.{gain}_after_T1.sampled").status == FAILS


def test_fteso_alpha_out_of_range_is_refused():
    """The ParamSpec for alpha1 is (0, 1): 1.2 is refused by validation before any row is built;
    the preset's 0.6 makes the exponent row hold."""
    d = load_design("fteso_csmc", "exp")
    with pytest.raises(DesignError):
        d.with_values(observer__alpha1=1.2)
    assert _row(fc.conditions(d, [], full=False), "observer.alpha1").status == HOLDS


def test_sampled_loop_fails_for_large_k5():
    """The paper's law (43) sampled (explicit): Ts*k5 = 3 (k5 = 3e4 at Ts = 1e-4) gives
    |1 - 3| = 2 > 1, the gating sampled row fails.  The implicit (projection) law's multiplier
    1/(1 + Ts*k5) is below 1 for every gain: the same k5 passes."""
    d = load_design("fteso_csmc", "exp").with_values(controller__k5=3e4)
    assert check_design(d.with_values(design__controller="explicit"), full=False).exit_status == 1
    assert check_design(d.with_values(design__controller="implicit"), full=False).exit_status == 0


def _cli(*args, tmp=None):
    return subprocess.run([sys.executable, "-m", "pt_codegen.cli", "conditions", *args], cwd=tmp or ROOT,
                          capture_output=True, text=True, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})


@pytest.mark.long  # over ~3.5 s with empty caches: CI's test-ci-slow runs it
def test_cli_exit_codes(tmp_path):
    """Exit 0 for both presets (checkable rows hold), 1 when k5 = 3e4 makes the sampled row fail,
    2 for an out-of-range exponent (bad input)."""
    assert _cli("spteso_ptnsmc", "--preset", "sim-a").returncode == 0
    assert _cli("fteso_csmc", "--preset", "exp").returncode == 0
    bad = tmp_path / "k5.toml"
    bad.write_text('[design]\ncontroller = "explicit"\n[controller]\nk5 = 3.0e4\n')
    assert _cli("fteso_csmc", "--preset", "exp", "--design-file", str(bad)).returncode == 1
    bad.write_text("[observer]\nalpha1 = 1.2\n")
    assert _cli("fteso_csmc", "--preset", "exp", "--design-file", str(bad)).returncode == 2
