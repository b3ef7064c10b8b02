"""Every committed design on six instruction sets, two compilers, -O0 and -O3, under qemu-user,
compared bit for bit with the Python reference in closed loop (``make cross-isa``).

For each design of ``generated/`` the Python reference closes the loop with the plant over
``--steps`` samples (3000 by default; :func:`pt_codegen.pil.trace.record`, the PIL's trace); the
recorded inputs are replayed through the design's C, built statically for the target with the
replay harness (:func:`pt_codegen.toolchain.harness.replay_source`) and run under qemu-user
(natively on x86-64).  Every status, output and state field of every sample must have the
reference's bits (any NaN matches any NaN); a design that calls a C library function of
:data:`pt_codegen.pil.check.LIBM` (fteso_csmc's ``pow``) passes when every field is within
``LIBM_TOL`` of its range instead, as in the PIL.  A configuration the source refuses
(``#error``: ``FLT_EVAL_METHOD``, see the header's "Same bits") must fail to compile with a
message that names the flag; the opt-in rows build it anyway with the documented macro and
report how far the values are (within the elementary functions' ulp bounds, not the same bits).

Flags: the header's (``STRICT_FLAGS``: ``-std=c99 -ffp-contract=off`` and the warnings), except
the rows marked "default contraction", which leave out ``-ffp-contract=off`` to show that the
source's ``#pragma STDC FP_CONTRACT OFF`` is what keeps clang from fusing.  Builds are cached in
``out/cross-isa/`` by the hash of their sources and command; two run at a time.  Writes the table
between ``<!-- cross-isa:begin -->`` and ``<!-- cross-isa:end -->`` of ``docs/embedded.md``.
Exit 0 when every row is as expected, 1 otherwise, 2 when a tool is missing.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import shutil
import struct
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from pt_codegen.reports.docblock import replace_block
from pt_codegen.backends.c import ALLOW_EXCESS_PRECISION
from pt_codegen.toolchain.build import SINGLE_FLAGS, STRICT_FLAGS, load_manifest
from pt_codegen.toolchain.harness import c_api, replay_source
from pt_codegen.pil.check import LIBM_TOL, libm_calls
from pt_codegen.pil.trace import record

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- cross-isa:begin -->", "<!-- cross-isa:end -->"
#: target -> (gcc command, clang command, qemu-user runner or None, byte order)
TARGETS = {
    "x86-64": (["gcc"], ["clang"], None, "<"),
    "i686 SSE": (["i686-linux-gnu-gcc", "-msse2", "-mfpmath=sse"],
                 ["clang", "--target=i686-linux-gnu", "-msse2", "-mfpmath=sse"], "qemu-i386", "<"),
    "i686 x87": (["i686-linux-gnu-gcc", "-mfpmath=387"], ["clang", "--target=i686-linux-gnu"], "qemu-i386", "<"),
    "aarch64": (["aarch64-linux-gnu-gcc"], ["clang", "--target=aarch64-linux-gnu"], "qemu-aarch64", "<"),
    "riscv64": (["riscv64-linux-gnu-gcc"], ["clang", "--target=riscv64-linux-gnu"], "qemu-riscv64", "<"),
    "ppc64le": (["powerpc64le-linux-gnu-gcc"], ["clang", "--target=powerpc64le-linux-gnu"], "qemu-ppc64le", "<"),
    "s390x": (["s390x-linux-gnu-gcc"], ["clang", "--target=s390x-linux-gnu"], "qemu-s390x", ">"),
}
#: Debian packages of the tools (``make cross-isa`` installs the missing ones).
PACKAGES = {"gcc": "gcc", "clang": "clang", "i686-linux-gnu-gcc": "gcc-i686-linux-gnu",
            "aarch64-linux-gnu-gcc": "gcc-aarch64-linux-gnu", "riscv64-linux-gnu-gcc": "gcc-riscv64-linux-gnu",
            "powerpc64le-linux-gnu-gcc": "gcc-powerpc64le-linux-gnu", "s390x-linux-gnu-gcc": "gcc-s390x-linux-gnu",
            "qemu-i386": "qemu-user", "qemu-aarch64": "qemu-user", "qemu-riscv64": "qemu-user",
            "qemu-ppc64le": "qemu-user", "qemu-s390x": "qemu-user"}


@dataclass(frozen=True)
class Config:
    target: str
    compiler: str
    opt: str
    extra: tuple = ()  # more flags (the opt-in macro)
    contract_default: bool = False  # leave out -ffp-contract=off

    @property
    def label(self) -> str:
        notes = [f"-D{ALLOW_EXCESS_PRECISION}"] * bool(self.extra) + ["default contraction"] * self.contract_default
        return f"{self.target} {self.compiler} {self.opt}" + (f" ({', '.join(notes)})" if notes else "")

    @property
    def opt_in(self) -> bool:
        return bool(self.extra)


def configs() -> list[Config]:
    """The matrix: every target x {gcc, clang} x {-O0, -O3}; the x87 opt-in (gcc, clang, -O3);
    clang -O3 with its default contraction on aarch64 and x86-64 -march=haswell (FMA targets)."""
    out = [Config(t, c, o) for t in TARGETS for c in ("gcc", "clang") for o in ("-O0", "-O3")]
    out += [Config("i686 x87", c, "-O3", (f"-D{ALLOW_EXCESS_PRECISION}",)) for c in ("gcc", "clang")]
    out += [Config("s390x", "gcc", "-O3", (f"-D{ALLOW_EXCESS_PRECISION}",))]
    out += [Config("aarch64", "clang", "-O3", contract_default=True),
            Config("x86-64", "clang", "-O3 -march=haswell", contract_default=True)]
    return out


def command(cfg: Config, m: dict) -> tuple[list[str], str | None, str]:
    """(compiler command without sources and output, qemu runner, byte order) of ``cfg``."""
    gcc, clang, runner, order = TARGETS[cfg.target]
    flags = [f for f in STRICT_FLAGS if not (cfg.contract_default and f == "-ffp-contract=off")]
    # float designs: -Wdouble-promotion too, except in the opt-in builds (under FLT_EVAL_METHOD 1
    # gcc reports every float operation evaluated in double)
    flags += [f for f in SINGLE_FLAGS if not (cfg.opt_in and f == "-Wdouble-promotion")] if m["precision"] == "float" else []
    return [*(gcc if cfg.compiler == "gcc" else clang), *cfg.opt.split(), *flags, *cfg.extra, "-static"], runner, order


@dataclass
class Row:
    design: str
    config: Config
    verdict: str  # "bit for bit", "within LIBM_TOL", "refused", "opt-in", "FAILED"
    detail: str
    ok: bool


def build(gen_dir: Path, cfg: Config, cache: Path) -> tuple[Path | None, str]:
    """(executable, "") or (None, the compiler's first error line); cached by content."""
    m = load_manifest(gen_dir)
    cmd, _, _ = command(cfg, m)
    src = gen_dir / m["files"]["source"]
    harness = replay_source(m)
    key = hashlib.sha256("\0".join([*cmd, src.read_text(), (gen_dir / m["files"]["header"]).read_text(),
                                    harness]).encode()).hexdigest()[:20]
    work = cache / key
    exe, err = work / "replay", work / "error.txt"
    if exe.is_file():
        return exe, ""
    if err.is_file():
        return None, err.read_text()
    work.mkdir(parents=True, exist_ok=True)
    (work / "replay.c").write_text(harness, encoding="utf-8")
    res = subprocess.run([*cmd, f"-I{gen_dir}", str(src), str(work / "replay.c"), "-o", str(exe) + ".tmp", "-lm"],
                         capture_output=True, text=True)
    if res.returncode != 0 or res.stderr.strip():
        lines = [ln.split("error: ", 1)[-1].strip() for ln in res.stderr.splitlines() if "error: " in ln]
        err.write_text(" ".join(lines) or res.stderr.strip()[:300], encoding="utf-8")
        return None, err.read_text()
    Path(str(exe) + ".tmp").rename(exe)
    return exe, ""


def run(exe: Path, runner: str | None, order: str, m: dict, rows: list[list[float]]) -> list[tuple[int, list[float]]]:
    """Statuses and (outputs + state) per sample of the replay harness on ``rows``."""
    a = c_api(m)
    data = b"".join(struct.pack(f"{order}{len(r)}d", *r) for r in rows)
    res = subprocess.run(([runner] if runner else []) + [str(exe)], input=data, capture_output=True, timeout=600)
    n = len(a["outputs"]) + len(a["state"])
    size = 4 + 8 * n
    blob = res.stdout
    return [(struct.unpack_from(f"{order}i", blob, off)[0], list(struct.unpack_from(f"{order}{n}d", blob, off + 4)))
            for off in range(0, len(blob) - size + 1, size)]


def _same(a: float, b: float) -> bool:
    return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))


def _distance(got: list[float], ref: list[float]) -> float:
    """max |got - ref| over the samples where the bits differ, over the reference's range."""
    diffs = [abs(g - r) if math.isfinite(g - r) else math.inf for g, r in zip(got, ref) if not _same(g, r)]
    if not diffs:
        return 0.0
    fin = [v for v in ref if math.isfinite(v)]
    span = (max(fin) - min(fin)) if fin else 0.0
    return max(diffs) / span if span > 0 else math.inf


def compare(trace, names: list[str], got: list[tuple[int, list[float]]], libm: bool) -> tuple[bool, str]:
    """(within LIBM_TOL with the same statuses, a description): "N samples" when every status
    and field has the reference's bits, else the first difference and the worst field."""
    if len(got) != len(trace.rows):
        return False, f"the target wrote {len(got)} of {len(trace.rows)} samples"
    cols = ["status", *names]
    mine = [[float(s), *vals] for s, vals in got]
    refs = [[float(s), *(rec[n] for n in names)] for s, rec in zip(trace.statuses, trace.records)]
    first = next(((k, cols[i]) for k, (a, b) in enumerate(zip(mine, refs))
                  for i, (x, y) in enumerate(zip(a, b)) if not _same(x, y)), None)
    if first is None:
        return True, f"{len(got)} samples"
    dist = {c: _distance([a[i] for a in mine], [b[i] for b in refs]) for i, c in enumerate(cols)}
    where = max(dist, key=dist.get)
    text = f"first difference at sample {first[0]} ({first[1]}); worst: {where} off by {dist[where]:.1e} of its range"
    return libm and dist["status"] == 0.0 and dist[where] <= LIBM_TOL, text


def expected(cfg: Config, single: bool) -> str:
    """What a row must show: "refused" where the header says the source refuses to compile
    (FLT_EVAL_METHOD 2 on x87; 1 for float, gcc's s390x under -std=c99), "opt-in" for the
    opt-in builds (any values: measured), else the reference's values."""
    if cfg.opt_in:
        return "opt-in"
    if cfg.target == "i686 x87" or (cfg.target == "s390x" and single and cfg.compiler == "gcc"):
        return "refused"
    return "values"


def check(gen_dir: Path, cfg: Config, trace, cache: Path) -> Row:
    """One design on one configuration, judged against :func:`expected`."""
    m = load_manifest(gen_dir)
    want = expected(cfg, m["precision"] == "float")
    exe, err = build(gen_dir, cfg, cache)
    if exe is None:
        named = "FLT_EVAL_METHOD" in err and ALLOW_EXCESS_PRECISION in err
        return Row(m["name"], cfg, "refused" if named else "FAILED (compile)", err, named and want == "refused")
    _, runner, order = command(cfg, m)
    api = c_api(m)
    names = [f"out.{n}" for n, _ in api["outputs"]] + [f"st.{n}" for n, _ in api["state"]]
    libm = bool(libm_calls((gen_dir / m["files"]["source"]).read_text()))
    within, detail = compare(trace, names, run(exe, runner, order, m, trace.rows), libm)
    if want == "opt-in":
        return Row(m["name"], cfg, "opt-in", detail, True)
    if detail.endswith(" samples"):
        verdict = "bit for bit"
    else:
        verdict = f"within {LIBM_TOL:g} (libm pow)" if within else "FAILED"
    return Row(m["name"], cfg, verdict, detail, want == "values" and verdict != "FAILED")


def missing_tools() -> list[str]:
    """Commands of :data:`TARGETS` that are not installed."""
    need = {c for t in TARGETS.values() for c in (t[0][0], t[1][0], t[2]) if c}
    return sorted(c for c in need if shutil.which(c) is None)


def table(rows: list[Row], designs: list[str], steps: int) -> str:
    """The markdown section: one line per configuration, one column per design."""
    cfgs = list(dict.fromkeys(r.config for r in rows))
    cell = {(r.config, r.design): r for r in rows}
    short = {"bit for bit": "bit for bit", "refused": "refused (#error)", "opt-in": "opt-in"}
    head = "| configuration | " + " | ".join(f"`{d}`" for d in designs) + " |"
    lines = [head, "|" + "---|" * (len(designs) + 1)]
    for c in cfgs:
        cells = []
        for d in designs:
            r = cell[(c, d)]
            text = short.get(r.verdict, r.verdict)
            if r.verdict == "opt-in" or r.verdict.startswith("within") or r.verdict.startswith("FAILED"):
                text += f": {r.detail}"
            cells.append(text + ("" if r.ok else " **(unexpected)**"))
        lines.append(f"| {c.label} | " + " | ".join(cells) + " |")
    refusals = sorted({r.detail for r in rows if r.verdict == "refused"})
    ok = sum(r.ok for r in rows)
    out = [f"{len(rows)} runs ({len(cfgs)} configurations x {len(designs)} designs), {steps} closed-loop samples each; "
           f"{ok} as expected, {len(rows) - ok} not.", "", *lines, "", "The refusals' messages:", ""]
    return "\n".join(out + [f"- `{t}`" for t in refusals]) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "cross-isa")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "embedded.md")
    ap.add_argument("--no-doc", action="store_true", help="print the table only")
    args = ap.parse_args(argv)
    if missing := missing_tools():
        print(f"cross_isa: missing {', '.join(missing)} (Debian: apt-get install "
              f"{' '.join(sorted({PACKAGES[c] for c in missing}))}; make cross-isa installs them)", file=sys.stderr)
        return 2
    dirs = sorted(p for p in args.generated.iterdir() if (p / "manifest.json").is_file())
    t0 = time.monotonic()
    traces = {d: record(d, args.steps) for d in dirs}
    jobs = [(d, c) for c in configs() for d in dirs]
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(lambda dc: check(dc[0], dc[1], traces[dc[0]], args.cache), jobs))
    section = table(rows, [d.name for d in dirs], args.steps)
    print(section)
    print(f"cross_isa: {len(rows)} runs in {time.monotonic() - t0:.0f} s")
    if not args.no_doc:
        replace_block(args.doc, BEGIN, END, section, "Embedded builds")
    return 0 if all(r.ok for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
