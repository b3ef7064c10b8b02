"""design.noise_std: the filtered position's increment (derived from plant (2)) against the exact
flow of the plant over one held sample, its gain, and the step with it (issue 18)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from pt_codegen.model.schemes import position_filter
from pt_codegen.model.schemes import pteso_ptsmc as scheme

P = scheme.symbols()
A0, A1, B0, TS = 3.2066e6, 2372.0, 5.255e7, 1e-4
TS_SYM = sp.Symbol("Ts", real=True)


def _exact(x1, x2, u, d):
    """x(Ts) of (2) from (x1, x2), u and d held (matrix exponential)."""
    A = np.array([[0.0, 1.0, 0.0], [-A0, -A1, B0 * u + d], [0.0, 0.0, 0.0]])
    return scipy.linalg.expm(A * TS) @ np.array([x1, x2, 1.0])


def _delta(inc, v0, v1, d):
    f = sp.lambdify((inc.v0, inc.v1, inc.d0, inc.d1), inc.delta.xreplace({P.a0: A0, P.a1: A1, P.b0: B0, TS_SYM: TS}))
    return f(v0, v1, d, d)


@pytest.mark.parametrize("x1, x2, u, d", [(10.0, 600.0, 0.3, 5e5), (3.0, -400.0, 1.1, -2e5), (0.0, 0.0, 2.0, 0.0)])
def test_increment_is_the_integral_of_the_velocity(x1, x2, u, d):
    """Delta(v0, v1) equals x1(Ts) - x1(0) of the exact flow to the Hermite rule's remainder."""
    inc = position_filter.increment(P, TS_SYM)
    end = _exact(x1, x2, u, d)
    got = _delta(inc, x2, end[1], d)
    A = np.array([[0.0, 1.0], [-A0, -A1]])
    xdot = np.array([x2, -A0 * x1 - A1 * x2 + B0 * u + d])
    rate4 = max(abs((np.linalg.matrix_power(A, 3) @ (scipy.linalg.expm(A * s) @ xdot))[1]) for s in np.linspace(0, TS, 11))
    assert abs(got - (end[0] - x1)) <= 2 * position_filter.remainder_bound(TS, rate4) + 1e-12


def test_increment_check_catches_a_dropped_spring_term(monkeypatch):
    """Planted defect: the plant's a0 left out of the end accelerations -> the check fails."""
    real = position_filter.plant_rhs
    monkeypatch.setattr(position_filter, "plant_rhs", lambda x1, x2, u, d, a0, a1, b0: real(x1, x2, u, d, 0, a1, b0))
    with pytest.raises(AssertionError):
        test_increment_is_the_integral_of_the_velocity(10.0, 600.0, 0.3, 5e5)


def test_gain_minimises_the_bound_and_is_one_without_noise():
    q = 6.8e-8
    assert position_filter.filter_gain(0.0, q) == 1.0
    for sigma in (1e-3, 1e-2):
        K = position_filter.filter_gain(sigma, q)
        f = lambda k: q / k + position_filter.NOISE_SIGMAS * sigma * position_filter.noise_gain(k)  # noqa: E731
        assert 0 < K < 1 and f(K) <= min(f(K * 0.9), f(K * 1.1))


@pytest.mark.long
def test_conditions_row_of_the_filter(tmp_path, monkeypatch):
    """`conditions --json` on a design stating design.noise_std: the filter's row holds (bound
    below sigma); planted defect: a gain of 1 (no filtering) -> the row fails."""
    import json

    from pt_codegen.cli import main
    from pt_codegen.lowering import position

    f = tmp_path / "noise.toml"
    f.write_text("[design]\nnoise_std = 0.01\n", encoding="utf-8")

    def row():
        out = tmp_path / "c.json"
        assert main(["conditions", "pteso_ptsmc", "--preset", "sim-a", "--design-file", str(f), "--json", str(out)]) in (0, 1)
        return {r["key"]: r for r in json.loads(out.read_text(encoding="utf-8"))["rows"]}["sampled.generated.position_filter"]

    assert row()["status"] == "holds"
    real = position.gain
    monkeypatch.setattr(position, "gain", lambda d: (1.0, real(d)[1]))
    assert row()["status"] == "fails"


@pytest.mark.parametrize("preset, text, key", [
    ("exp", "[design]\nnoise_std = 0.01\n", "design.noise_std"),
    ("sim-a", "[design]\nnoise_std = 0.01\ndelay = \"1\"\n", "design.noise_std"),
    ("sim-a", "[design]\nestimate = \"ramp\"\ndiscretization = \"rk4\"\n", "design.estimate"),
    ("sim-a", "[design]\nbias = \"dhat_rate\"\ndiscretization = \"euler\"\n", "design.bias"),
    ("sim-a", "[design]\nramp_gain = 0.5\ndiscretization = \"rk4\"\n", "design.ramp_gain"),
    ("sim-a", "[design]\nramp_gain = 0.5\ncontroller = \"explicit\"\n", "design.ramp_gain")])
def test_options_the_design_cannot_take_are_refused_in_one_line(tmp_path, capsys, preset, text, key):
    """A law option the design cannot take: one line naming the file and key, exit 2 (the
    lowering's own ValueError, exit 3, is the planted defect: option_checks emptied)."""
    from pt_codegen.cli import main

    f = tmp_path / "d.toml"
    f.write_text(text, encoding="utf-8")
    args = ["generate", "pteso_ptsmc", "--preset", preset, "--design-file", str(f), "--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and str(f) in err[0]


def test_refusal_check_catches_a_missing_option_check(tmp_path, monkeypatch):
    from pt_codegen.cli import main
    from pt_codegen.model.schemes import sampled_law

    monkeypatch.setattr(sampled_law, "option_checks", lambda values: [])
    f = tmp_path / "d.toml"
    f.write_text("[design]\nnoise_std = 0.01\n", encoding="utf-8")
    assert main(["generate", "pteso_ptsmc", "--preset", "exp", "--design-file", str(f), "--out", str(tmp_path / "o")]) != 2
