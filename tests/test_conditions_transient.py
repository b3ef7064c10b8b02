"""The conditions row of the deployed discrete observer (issue 10 item 9): the product of the
generated step's own error maps over [0, T1) contracts, as the continuous observer's transition
matrix does; the maps are the step's (Phi - L(rho_k) C); a planted gain defect makes the row fail."""
from __future__ import annotations

import numpy as np
import pytest

from pt_codegen.analysis.conditions import transient
from pt_codegen.analysis.conditions.model import FAILS, HOLDS
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.analysis.zoh_accuracy import load_reference


@pytest.fixture(scope="module")
def sim_a():
    d = load_design("pteso_ptsmc", "sim-a")
    return d, build_step(d)


def test_maps_are_the_steps_phi_minus_gain(sim_a):
    """Each measured J_k (scaled) is Phi - L(rho_k) e1' with the reference's Phi constants and the
    gain the step caches at that sample (1e-9 of the largest entry)."""
    d, prog = sim_a
    ref = load_reference(d, prog)
    Ts = d.Ts
    scale = np.array([1.0, Ts, Ts**2])
    phi = np.array(ref.Phi, dtype=float)
    for k in (0, 57, transient.transient_samples(d) - 1):
        J = transient._step_map(ref, d, k, scale)
        st, p, inp, out = ref.State(), ref.Params(), ref.Input(), ref.Output()
        st.tick = k
        assert ref.step(st, p, inp, out) == ref.OK
        L = np.array([st.gain_L1, st.gain_L2, st.gain_L3])
        want = phi - np.outer(L, [1.0, 0.0, 0.0])
        want = np.diag(scale) @ want @ np.diag(1 / scale)
        assert np.max(np.abs(J - want)) <= 1e-9 * np.max(np.abs(want)), (k, J, want)


def test_sampled_observer_contracts_like_the_continuous_one(sim_a):
    d, prog = sim_a
    r = transient.transient_product(d, prog)
    assert r.samples == 100
    assert r.norm < 1e-8 and r.continuous_norm < 1e-8
    assert 0.1 < r.norm / r.continuous_norm < 10  # the same order of contraction
    row = transient.transient_row(d, prog, "g")
    assert row.status == HOLDS and row.gating


def test_a_sign_flipped_gain_makes_the_row_fail(sim_a, monkeypatch):
    """Planted: L3's constant NAck[3][2] negated in the loaded step (L3 = -d3*w3).  The error maps
    then grow the error: ||D P D^-1|| > 1 and the row fails and blocks the report."""
    d, prog = sim_a

    def planted(design, prog_=None):
        ref = load_reference(design, prog_)
        rows = [list(r) for r in ref.NAck]
        rows[3][2] = -rows[3][2]
        ref.NAck = tuple(tuple(r) for r in rows)
        return ref

    monkeypatch.setattr(transient, "load_reference", planted)
    row = transient.transient_row(d, prog, "g")
    assert row.status == FAILS and row.blocks, row
