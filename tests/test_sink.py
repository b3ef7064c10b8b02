"""The lazy-arms pass (pt_codegen/lowering/sink.py): a select whose arm is computed by operations
nothing else reads becomes a branch.  The step must compute the same bits with and without it,
and the generated tanh's exp must sit in the arm that uses it."""
from __future__ import annotations

import math

import numpy as np
import pytest

import pt_codegen.lowering as lowering
from pt_codegen.toolchain.build import load_reference
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.lowering.elementary.expand import expand_call
from pt_codegen.codegen.emit import generate
from pt_codegen.lowering.nodes import LIf, Op

VARIANTS = [("zoh", "implicit", "double"), ("rk4", "explicit", "double"), ("rk4", "implicit", "single")]


def _bits(x) -> str:
    return x.hex() if isinstance(x, float) else repr(x)


def _run(mod, inputs) -> list[tuple]:
    st, p, out = mod.State(), mod.Params(), mod.Output()
    mod.init(st, p)
    rows = []
    for inp in inputs:
        status = mod.step(st, p, mod.Input(**inp), out)
        rows.append((status, *(_bits(v) for v in vars(out).values()), *(_bits(v) for v in vars(st).values())))
    return rows


@pytest.mark.parametrize("method, law, precision", VARIANTS)
def test_same_bits_with_and_without_lazy_arms(tmp_path, monkeypatch, method, law, precision):
    """The Python reference printed with the pass and without it (the pass replaced by the
    identity) agree bit for bit in every status, output and state field over 1500 random
    samples whose tanh arguments span the kernel, the exp path and the +-1 tail, with NaN,
    inf and out-of-bound inputs among them.  (Planted defect: the branch's arms swapped in
    sink._branch fails.)"""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__discretization=method, design__controller=law,
                                                          design__precision=precision)
    lazy = load_reference(generate(d.with_values(design__name="lazy"), tmp_path / "a"))
    monkeypatch.setattr(lowering, "lazy_selects", lambda body: list(body))
    eager = load_reference(generate(d.with_values(design__name="eager"), tmp_path / "b"))
    rng = np.random.default_rng(7)
    names = [f for f in vars(lazy.Input())]
    inputs = []
    for k in range(1500):
        scale = 10.0 ** rng.uniform(-6, 2)
        inp = {n: float(rng.normal(0.0, scale) * (1e3 if n != "y" and n != "xd" else 1.0)) for n in names}
        if k % 97 == 5:
            inp[names[k % len(names)]] = [math.nan, math.inf, -math.inf, 1e300][k % 4]
        inputs.append(inp)
    assert _run(lazy, inputs) == _run(eager, inputs)


def _ops_outside_branches(body, inside: bool = False):
    for st in body:
        if isinstance(st, Op):
            yield st, inside
        elif isinstance(st, LIf):
            yield from _ops_outside_branches(st.then, True)
            yield from _ops_outside_branches(st.orelse, True)


def test_tanh_exp_is_computed_in_its_arm_only():
    """In the lowered step of the explicit sim-a design (rk4: the zoh observer's gain calls expm1,
    whose exp core has the same 1/ln 2 multiplication), every operation of tanh's exp(2|x|)
    (recognised by its 1/ln 2 multiplication) sits inside a branch that the body of the
    sliding-mode phase opens for it, not in the phase's straight-line code (without the pass it
    is: planted by replacing the pass by the identity, this test fails)."""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__controller="explicit", design__discretization="rk4")
    prog = build_step(d)
    _, step = lowering.lower_program(prog, expand_call)
    inv_ln2 = (1 / math.log(2)).hex()
    hits = [(op, inside) for op, inside in _ops_outside_branches(step.body)
            if op.op == "mul" and any(getattr(a, "bits", None) == inv_ln2 for a in op.args)]
    assert hits, "no exp in the step"
    depth = {}

    def walk(body, level):
        for st in body:
            if isinstance(st, Op) and st in [h for h, _ in hits]:
                depth[id(st)] = level
            elif isinstance(st, LIf):
                walk(st.then, level + 1)
                walk(st.orelse, level + 1)
    walk(step.body, 0)
    # params_ok, input check and the Gamma2 phase open three levels; the tanh's arms at least two more
    assert all(level >= 5 for level in depth.values()), depth
