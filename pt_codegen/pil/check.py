"""Run the PIL of one design: record the trace, build, emulate, compare bit for bit."""
from __future__ import annotations

import json
import math
import re
import struct
import statistics
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pt_codegen.toolchain.build import load_manifest
from pt_codegen.codegen.outdir import MARK, MARK_KEY
from pt_codegen.design.design import SIM_SAMPLES_MAX
from pt_codegen.core.spec import shown
from pt_codegen.pil.boards import BOARDS
from pt_codegen.pil.target import PilError, build_image, emulate, tools
from pt_codegen.pil.trace import PHASES, bits, pack_inputs, phase_of, record


@dataclass
class Mismatch:
    sample: int
    field: str
    target: str
    reference: str


#: Functions whose results differ in the last bit between C libraries (sqrt, fabs, fmin, fmax
#: are exact in IEEE arithmetic and are not listed).
LIBM = ("pow", "exp", "cos", "sin", "tanh", "log", "atan")
#: A step that still calls one of them (the double baselines' pow) cannot be bit-exact across C
#: libraries: it passes when every field is within LIBM_TOL of its range over the trace.
LIBM_TOL = 1e-9


def libm_calls(c_text: str) -> list[str]:
    """The C library functions (of :data:`LIBM`, float or double) the step's source calls."""
    code = re.sub(r"/\*.*?\*/", "", c_text, flags=re.S)
    return sorted({m for m in re.findall(r"\b([a-z]+)\s*\(", code) if m.rstrip("f") in LIBM or m in LIBM})


@dataclass
class PilResult:
    design: str
    cpu: str
    precision: str
    steps: int
    mismatched_samples: int
    first: Mismatch | None
    fields_mismatched: dict[str, int]
    instructions: dict[str, dict[str, float]]  # phase -> min/median/max
    stack_max: int
    calibration: dict[str, float] = field(default_factory=dict)
    libm: list[str] = field(default_factory=list)
    max_rel_diff: dict[str, float] = field(default_factory=dict)  # |target - ref| / range, per field

    @property
    def bit_exact_required(self) -> bool:
        return not self.libm

    @property
    def ok(self) -> bool:
        if self.bit_exact_required:
            return self.mismatched_samples == 0
        return all(v <= LIBM_TOL for v in self.max_rel_diff.values())


#: Longest trace ``pil --steps`` accepts: the simulation's limit (``verify`` and ``simulate``
#: cap at the same number of samples).
STEPS_MAX = SIM_SAMPLES_MAX
#: Longest ``--timeout``, seconds (a day: a full trace runs in minutes).
TIMEOUT_MAX = 86400.0


def check_options(cpu: str, steps: int, timeout: float) -> None:
    """Refuse (:class:`PilError`, one line) a --cpu, --steps or --timeout out of range."""
    if cpu not in BOARDS:
        raise PilError(f"--cpu {shown(repr(cpu))}: one of {', '.join(BOARDS)}")
    if not 1 <= steps <= STEPS_MAX:
        raise PilError(f"--steps {steps}: a whole number in [1, {STEPS_MAX}]")
    if not (math.isfinite(timeout) and 0 < timeout <= TIMEOUT_MAX):
        raise PilError(f"--timeout {timeout!r}: seconds, a finite number in (0, {TIMEOUT_MAX:g}]")


def check_design_dir(gen_dir: Path) -> dict:
    """The manifest of ``gen_dir``, or :class:`PilError` naming what is wrong."""
    path = Path(gen_dir) / "manifest.json"
    where = f"'{shown(gen_dir, None)}'"
    if not Path(gen_dir).is_dir():
        raise PilError(f"{where}: no such folder")
    if not path.is_file():
        raise PilError(f"{where}: no manifest.json (not a generated design folder)")
    try:
        m = load_manifest(gen_dir)
        for key in ("name", "precision", "files", "structs", "functions"):
            m[key]
        source = Path(gen_dir) / m["files"]["source"]
    except (ValueError, KeyError, TypeError) as exc:
        raise PilError(f"'{shown(path, None)}': not a pt-codegen manifest ({shown(exc)})") from None
    if not source.is_file():
        raise PilError(f"{where}: {shown(m['files']['source'])} missing")
    return m


def _show(b: int, ctype: str) -> str:
    import struct
    if ctype in ("float", "double"):
        fmt, n = ("<f", 4) if ctype == "float" else ("<d", 8)
        return f"0x{b:0{2 * n}x} ({struct.unpack(fmt, b.to_bytes(n, 'little'))[0]!r})"
    return str(b)


def run_pil(gen_dir: Path, cpu: str = "cortex-m4f", steps: int = 2000, timeout: float = 300.0,
            work: Path | None = None, trace=None) -> PilResult:
    """Record the trace (unless given), build, emulate, compare (see the module docstring);
    ``work`` keeps the build (the image, the objects, the .su files)."""
    check_options(cpu, steps, timeout)
    m = check_design_dir(gen_dir)
    board = BOARDS[cpu]
    cc = tools()["arm-none-eabi-gcc"]
    trace = trace if trace is not None else record(Path(gen_dir), steps)
    types = {f"out.{f['name']}": f["type"] for f in m["structs"]["output"]["fields"]}
    types |= {f"st.{f['name']}": f["type"] for f in m["structs"]["state"]["fields"]}
    with tempfile.TemporaryDirectory(prefix="ptc-pil-") as tmp:
        wd = Path(work) if work else Path(tmp)
        elf = build_image(Path(gen_dir).resolve(), board, wd, cc)
        run = emulate(elf, board, wd, pack_inputs(trace, m["precision"]), m, timeout, len(trace.rows))
    first, bad, per_field = None, 0, {}
    for k, (ref, got, st_ref, st_got) in enumerate(zip(trace.records, run.values, trace.statuses, run.statuses)):
        wrong = [] if st_ref == st_got else [("status", str(st_got), str(st_ref))]
        for name, value in ref.items():
            want = bits(value, types[name])
            both_nan = types[name] in ("float", "double") and math.isnan(value) and math.isnan(_value(got[name], types[name]))
            if got[name] != want and not both_nan:  # a NaN's sign and payload are the platform's
                wrong.append((name, _show(got[name], types[name]), _show(want, types[name])))
        if wrong:
            bad += 1
            for w in wrong:
                per_field[w[0]] = per_field.get(w[0], 0) + 1
            if first is None:
                first = Mismatch(k, *wrong[0])
    rel = _relative_differences(trace.records, run.values, types)
    per_insn = run.calibration["ticks_per_instruction"]
    empty = run.calibration["empty_ticks"]
    insns: dict[str, dict[str, float]] = {}
    for ph in PHASES:
        xs = [(t - empty) / per_insn for k, t in enumerate(run.ticks) if phase_of(k, trace.bounds) == ph]
        if xs:
            insns[ph] = {"samples": len(xs), "min": min(xs), "median": statistics.median(xs), "max": max(xs)}
    libm = libm_calls((Path(gen_dir) / m["files"]["source"]).read_text(encoding="utf-8"))
    return PilResult(m["name"], cpu, m["precision"], len(trace.rows), bad, first, per_field, insns, max(run.stack),
                     run.calibration, libm, rel)


def _value(b: int, ctype: str) -> float:
    if ctype == "float":
        return struct.unpack("<f", b.to_bytes(4, "little"))[0]
    if ctype == "double":
        return struct.unpack("<d", b.to_bytes(8, "little"))[0]
    return float(b)


def _relative_differences(refs: list[dict], got: list[dict], types: dict[str, str]) -> dict[str, float]:
    """max |target - reference| over the trace / the reference's range, per field (inf when one
    side is NaN and the other is not)."""
    out = {}
    for name, ctype in types.items():
        r = [v if ctype in ("float", "double") else float(v) for v in (rec[name] for rec in refs)]
        t = [_value(g[name], ctype) for g in got]
        finite = [v for v in r if math.isfinite(v)]
        span = (max(finite) - min(finite)) if finite else 0.0
        worst = 0.0
        for a, b in zip(t, r):
            if a != b and not (math.isnan(a) and math.isnan(b)):
                worst = max(worst, abs(a - b) if math.isfinite(a - b) else math.inf)
        out[name] = worst / span if span > 0 else (0.0 if worst == 0 else math.inf)
    return out


def json_text(result: PilResult) -> str:
    """The result as JSON, marked as pt-codegen's (so ``--json`` may replace it later)."""
    return json.dumps({MARK_KEY: MARK, **asdict(result)}, indent=2) + "\n"


def is_pil_json(path: Path) -> bool:
    """True when ``path`` is a JSON file ``pil --json`` wrote (it carries the mark)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get(MARK_KEY) == MARK and "mismatched_samples" in data
