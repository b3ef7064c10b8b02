"""Hypothesis over the options of ``sweep`` (issue 22 item 6, beside tests/test_fuzz_options.py):
NaN, inf, negative, huge and garbled values of --grid, --samples, --seed, --timeout, --workers,
--chunk, --substeps, --scheduler and --rerun, with --out pointing anywhere (new, empty, the user's,
pt-codegen's, a file, a loop, below a file, control characters), with or without --resume: exit
0, 1 or 2 (argparse's usage errors included), never a traceback, exactly one error line on exit
2 with no raw control character, nothing outside --out touched and nothing of the user's inside.

The sweep's work after the output folder is opened (the builds, the cluster, the runs) is
replaced by a stand-in that writes its record through the folder, so each example takes
milliseconds; what is fuzzed is the option checks, the grid's parsing and size cap, the output
rule and the messages.  The fuzz is shown to fail on a planted defect (a refused --grid echoed
unescaped): the last test runs it deterministically with the defect and expects it to fail;
without the defect the same 400 examples pass.
"""
from __future__ import annotations


import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from test_fuzz_options import NASTY_TEXT, NUMBER_TEXT, PLACES, _make_places, _place, output_folder_made, run_checked

GRIDS = st.one_of(
    st.sampled_from(["controller.k0=300,3e4", "controller.k0=1:40:1000000000", "controller.k0=300:3e4:3:log",
                     "plant.a0=2.56e6:3.85e6", "controller.kk=1,2", "controller.k0=", "=1", "sim.noise_std=-1,0",
                     "observer.l1=1,10", "design.controller=explicit,implicit", "controller.k0=nan,1"]),
    NUMBER_TEXT.map(lambda t: f"controller.k0={t}"),
    NUMBER_TEXT.map(lambda t: f"controller.k1=1:40:{t}"),
    NASTY_TEXT.map(lambda t: f"{t}={t}"),
)
SCHEDULERS = st.one_of(st.sampled_from(["tcp://127.0.0.1", "ucx://127.0.0.1:1", "tcp://:1", "tcp://[::1", "x"]),
                       NASTY_TEXT)


#: Valid values of each option (drawn half of the time, so that most examples reach the folder).
VALID = {"--samples": ["2", "3"], "--seed": ["0", "7", str(2**64 - 1)], "--timeout": ["5", "0.5"],
         "--workers": ["1", "2"], "--chunk": ["1", "64"], "--substeps": ["10", "4"]}


@st.composite
def sweep_lines(draw, root):
    nasty = draw(NASTY_TEXT)
    out = _place(root, draw(st.sampled_from(PLACES)), nasty)
    argv = ["sweep", "pteso_ptsmc", "--quiet", "--no-plots", "--out", str(out)]
    if draw(st.integers(0, 9)) == 0:
        return argv + ["--rerun", draw(NUMBER_TEXT)], out
    argv += ["--grid", draw(GRIDS) if draw(st.integers(0, 3)) == 0 else "controller.k0=300,3e4"]
    if draw(st.integers(0, 3)) == 0:
        argv += ["--grid", draw(GRIDS)]
    for opt, good in VALID.items():
        if draw(st.integers(0, 3)) == 0:
            argv += [opt, draw(NUMBER_TEXT) if draw(st.integers(0, 3)) == 0 else draw(st.sampled_from(good))]
    if draw(st.integers(0, 5)) == 0:
        argv += ["--scheduler", draw(SCHEDULERS)]
    if draw(st.integers(0, 3)) == 0:
        argv.append("--resume")
    return argv, out


def _stub(monkeypatch) -> None:
    from pt_codegen.sweep import session, store

    def stand_in(args, base, plan, record, folder) -> int:
        store.write_record(folder, store.recorded_options(args), "stand-in", len(plan))
        return 0

    monkeypatch.setattr(session, "_run", stand_in)


def _one(tmp_path_factory, capsys, monkeypatch, data) -> None:
    root = tmp_path_factory.mktemp("sweep_opts")
    _make_places(root)
    with output_folder_made(root / "ours"):
        pass
    argv, out = data.draw(sweep_lines(root))
    _stub(monkeypatch)
    run_checked(root, argv, out, capsys, "sweep exit", strict=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_sweep_options_exit_0_1_or_2_and_touch_nothing_outside_the_output(tmp_path_factory, capsys, monkeypatch,
                                                                               data):
    _one(tmp_path_factory, capsys, monkeypatch, data)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_sweep_options_many_examples(tmp_path_factory, capsys, monkeypatch, data):
    _one(tmp_path_factory, capsys, monkeypatch, data)


@pytest.mark.long  # over ~3 s with empty caches (an end-to-end CLI run): CI's test-ci-slow runs it
def test_the_fuzz_catches_a_planted_unescaped_message(tmp_path_factory, capsys, monkeypatch):
    """Planted defect: a refused --grid echoed as given (its control characters and newlines
    unescaped) instead of through repr; the fuzz above, run deterministically, finds it."""
    from pt_codegen.core.spec import DesignError
    from pt_codegen.sweep import plan

    real = plan.parse_axis

    def planted(text, kinds, monte_carlo=False):
        try:
            return real(text, kinds, monte_carlo)
        except DesignError:
            raise DesignError(f"--grid {text}: refused") from None

    monkeypatch.setattr(plan, "parse_axis", planted)

    @settings(max_examples=400, deadline=None, derandomize=True, database=None, phases=[Phase.generate],
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(data=st.data())
    def fuzz(data):
        _one(tmp_path_factory, capsys, monkeypatch, data)

    with pytest.raises(AssertionError):
        fuzz()
