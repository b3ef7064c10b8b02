"""The FMU against FMI 2.0 (issue 22 item 2, issue 19 item 7): the co-simulation state machine,
refused communication steps, invalid parameters at initialization, every refusal's reason at
the logger; units and status codes in modelDescription.xml; the source build without
contraction; ``fmu --out`` never consuming or leaving a file it did not make."""
from __future__ import annotations

import math
import re
import platform
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.cli import main

fmpy = pytest.importorskip("fmpy", reason="fmpy not installed (pip install fmpy; make setup installs it)")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE  # noqa: E402
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE  # noqa: E402

NAME = "pteso_ptsmc_sim_a"


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> Path:
    require_compiler("gcc")
    out = tmp_path_factory.mktemp("fmu") / f"{NAME}.fmu"
    assert main(["fmu", str(GENERATED / NAME), "--out", str(out)]) == 0
    return out


class Instance:
    """One instance of the FMU with a logger that keeps every message."""

    def __init__(self, fmu: Path, tmp: Path) -> None:
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), unzipdir=str(tmp / "x"))
        self.log: list[str] = []
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

        def logger(env, name, status, category, message):
            self.log.append(message.decode())

        self.cb = fmi2CallbackFunctions()
        self.cb.logger = fmi2CallbackLoggerTYPE(logger)
        self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(lambda n, s: None)
        self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: None)
        self.f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="c")
        self.f.instantiate(callbacks=self.cb)

    def refused(self, call, *args, why: str) -> None:
        """``call`` returns fmi2Error (FMPy raises) and the logger got a line matching ``why`` (a regex)."""
        n = len(self.log)
        with pytest.raises(FMICallException):
            call(*args)
        assert any(re.search(why, m) for m in self.log[n:]), (why, self.log[n:])

    def ready(self) -> None:
        self.f.setupExperiment(startTime=0.0)
        self.f.enterInitializationMode()
        self.f.exitInitializationMode()


@pytest.fixture
def inst(fmu, tmp_path):
    i = Instance(fmu, tmp_path)
    yield i
    i.f.freeInstance()


def test_calls_out_of_order_are_refused_and_logged(inst):
    f = inst.f
    inst.refused(f.doStep, 0.0, 1e-4, why="fmi2DoStep: not allowed in state 'instantiated'")
    inst.refused(f.exitInitializationMode, why="not allowed in state 'instantiated'")
    inst.refused(f.getReal, [inst.vr["u"]], why="fmi2GetReal: not allowed")
    inst.refused(f.terminate, why="fmi2Terminate: not allowed")
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    inst.refused(f.doStep, 0.0, 1e-4, why="not allowed in state 'initialization mode'")
    inst.refused(f.enterInitializationMode, why="not allowed in state 'initialization mode'")
    f.exitInitializationMode()
    inst.refused(f.setupExperiment, None, 0.0, why="fmi2SetupExperiment: not allowed in state 'stepping'")
    f.doStep(0.0, 1e-4)
    f.terminate()
    inst.refused(f.doStep, 1e-4, 1e-4, why="not allowed in state 'terminated'")
    inst.refused(f.setReal, [inst.vr["y"]], [1.0], why="fmi2SetReal: not allowed in state 'terminated'")
    f.reset()  # back to instantiated: a full run again
    inst.ready()
    f.doStep(0.0, 1e-4)


@pytest.mark.parametrize("h,why", [
    (math.nan, "must be finite"), (math.inf, "must be finite"), (-1e-4, "the step positive"), (0.0, "the step positive"),
    (1e20, "more than 10000000 samples"), (1e300, "more than 10000000 samples"), (1.5e-4, "whole number of samples"),
    (3e-5, "whole number of samples")])
def test_bad_communication_steps_are_refused_and_the_time_stays(inst, h, why):
    inst.ready()
    inst.f.doStep(0.0, 1e-4)
    inst.refused(inst.f.doStep, 1e-4, h, why=f"^fmi2DoStep: .*{why}")
    assert inst.f.getRealStatus(2) == pytest.approx(1e-4)  # fmi2LastSuccessfulTime: unchanged, finite
    inst.f.doStep(1e-4, 2e-4)  # and the instance still steps
    assert inst.f.getRealStatus(2) == pytest.approx(3e-4)


def test_a_non_finite_or_jumping_communication_point_is_refused(inst):
    inst.ready()
    inst.refused(inst.f.doStep, math.nan, 1e-4, why="must be finite")
    inst.f.doStep(0.0, 1e-4)
    inst.refused(inst.f.doStep, 0.0, 1e-4, why="not where the last step ended")  # the same step twice
    inst.refused(inst.f.doStep, 1.0, 1e-4, why="not where the last step ended")
    inst.f.doStep(1e-4, 1e-4)


@pytest.mark.parametrize("param,value", [("rho0", math.nan), ("rho0", -1.0), ("k1", math.inf), ("T2", 0.0)])
def test_invalid_parameters_at_initialization_are_refused_and_logged(inst, param, value):
    if param not in inst.vr:
        pytest.skip(f"{param} is folded in this design")
    inst.f.setupExperiment(startTime=0.0)
    inst.f.enterInitializationMode()
    inst.f.setReal([inst.vr[param]], [value])
    inst.refused(inst.f.exitInitializationMode, why="fmi2ExitInitializationMode: a parameter is out of its range")
    inst.refused(inst.f.doStep, 0.0, 1e-4, why="not allowed in state 'error'")
    inst.f.reset()  # the way out: defaults again
    inst.ready()
    inst.f.doStep(0.0, 1e-4)


def test_unsupported_calls_are_logged(inst):
    inst.ready()
    inst.refused(inst.f.getFMUstate, why="fmi2GetFMUstate: not supported")
    inst.refused(inst.f.setInteger, [0], [1], why="fmi2SetInteger: no such variable")
    inst.refused(inst.f.getReal, [99999], why="fmi2GetReal: unknown value reference")


def test_units_and_every_status_code_are_in_the_model_description(fmu):
    from fmpy import read_model_description

    from pt_codegen.toolchain.build import load_manifest

    md = read_model_description(str(fmu))
    m = load_manifest(GENERATED / NAME)
    units = {u.name: u for u in md.unitDefinitions}
    assert {"um", "um/s", "V", "1/s", "s"} <= set(units)
    assert units["um"].baseUnit.m == 1 and units["um"].baseUnit.factor == pytest.approx(1e-6)
    assert (units["V"].baseUnit.kg, units["V"].baseUnit.m, units["V"].baseUnit.s, units["V"].baseUnit.A) == (1, 2, -3, -1)
    fields = {f["name"]: f["unit"] for k in ("input", "output", "params") for f in m["structs"][k]["fields"]}
    for v in md.modelVariables:
        if v.name in fields:
            assert v.unit == (None if fields[v.name] == "-" else fields[v.name]), v.name
    status = next(v for v in md.modelVariables if v.name == "status")
    for name, code in m["status"].items():
        assert f"{code} " in status.description, (name, status.description)
    assert len(m["status"]) >= 4
    out = subprocess.run([sys.executable, "-m", "fmpy.cli", "info", str(fmu)], capture_output=True, text=True)
    assert out.returncode == 0 and " um/s " in out.stdout and "3 parameters out of range" in out.stdout


def _rezip(root: Path, out: Path) -> Path:
    with zipfile.ZipFile(out, "w") as z:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(root).as_posix())
    return out


@pytest.mark.skipif(platform.machine() != "x86_64", reason="needs an x86-64 host with FMA (haswell) to show contraction")
@pytest.mark.parametrize("planted", [False, True], ids=["as-written", "pragmas-removed"])
def test_fmpys_source_build_with_fma_gives_the_references_bits(fmu, tmp_path, planted):
    """FMPy rebuilds the binary from sources/ with its own CMake and -march=haswell (FMA, gcc's
    default contraction): the closed loop is still the reference's, bit for bit.  With fmu.c's
    pragmas removed (the planted defect) gcc fuses a*b + c and the loop differs."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed (apt-get install cmake; .ci/run installs it)")
    if "fma" not in Path("/proc/cpuinfo").read_text():
        pytest.skip("this CPU has no FMA")
    from fmpy.build import build_platform_binary

    from pt_codegen.fmu.cosim import closed_loop

    root = tmp_path / "u"
    zipfile.ZipFile(fmu).extractall(root)
    shutil.rmtree(root / "binaries")
    if planted:
        src = root / "sources" / "fmu.c"
        src.write_text("\n".join(ln for ln in src.read_text().splitlines() if not ln.startswith("#pragma")) + "\n")
    (tmp_path / "b").mkdir()
    build_platform_binary(root, build_dir=tmp_path / "b", cmake_options={"CMAKE_C_FLAGS:STRING": "-march=haswell"})
    r = closed_loop(_rezip(root, tmp_path / "r.fmu"), GENERATED / NAME, 300)
    assert r["bit_equal_u"] is (not planted), r


def test_the_shipped_cmake_lists_passes_no_contraction(fmu):
    text = zipfile.ZipFile(fmu).read("sources/CMakeLists.txt").decode()
    assert "-ffp-contract=off" in text and "fmu.c" in text


# --- fmu --out: nothing the user made is consumed, replaced or left behind ---------------------

def test_a_users_part_file_is_left_alone(tmp_path, capsys):
    require_compiler("gcc")
    part = tmp_path / ".b.fmu.part"
    part.write_text("mine")
    assert main(["fmu", str(GENERATED / NAME), "--out", str(tmp_path / "b.fmu")]) == 0
    assert part.read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".b.fmu.part", "b.fmu"]


def test_force_onto_a_folder_is_refused_before_the_build_and_leaves_nothing(tmp_path, capsys):
    (tmp_path / "d.fmu").mkdir()
    for _ in range(2):
        assert main(["fmu", str(GENERATED / NAME), "--out", str(tmp_path / "d.fmu"), "--force"]) == 2
        err = capsys.readouterr().err
        assert "d.fmu" in err and "is a folder" in err and ".part" not in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.fmu"]


def test_a_failed_build_leaves_no_temporary(tmp_path, capsys, monkeypatch):
    import pt_codegen.fmu.build as b

    def broken(*a, **k):
        raise RuntimeError("compiler crashed")

    monkeypatch.setattr(b, "_write_zip", broken)
    require_compiler("gcc")
    assert main(["fmu", str(GENERATED / NAME), "--out", str(tmp_path / "c.fmu")]) == 1
    assert list(tmp_path.iterdir()) == []


def test_control_characters_in_paths_are_escaped(tmp_path, capsys):
    bad = tmp_path / "x\nwrote ok\x1b[2J"
    assert main(["fmu", str(bad)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "\x1b" not in err and "\\n" in err
    require_compiler("gcc")
    out = tmp_path / "n\nx.fmu"
    assert main(["fmu", str(GENERATED / NAME), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert len(text.splitlines()) == 1 and text.startswith("wrote ") and "\\n" in text


def test_a_full_disk_names_the_fmu_not_a_temporary(tmp_path, capsys, monkeypatch):
    import errno

    import pt_codegen.fmu.build as b

    def full(root, out):
        raise OSError(errno.ENOSPC, "No space left on device", str(out))

    monkeypatch.setattr(b, "_write_zip", full)
    require_compiler("gcc")
    assert main(["fmu", str(GENERATED / NAME), "--out", str(tmp_path / "e.fmu")]) == 2
    err = capsys.readouterr().err
    assert "e.fmu" in err and "No space left" in err and ".tmp" not in err and len(err.splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []
