#!/usr/bin/env python3
"""Build every generated design for a Cortex-M4F and the host; report code size and stack.

For each folder under ``generated/`` with a manifest.json:

* ``arm-none-eabi-gcc`` (newlib headers) and ``clang --target=arm-none-eabi`` compile the
  design's C with ``-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2``, the
  strict flags of the project (plus -Wdouble-promotion -Wfloat-conversion for float designs)
  and ``-fstack-usage``; any diagnostic is a failure;
* gcc and clang compile it for the host with the same strict flags (a failure fails the run);
* ``arm-none-eabi-size`` gives .text/.data/.bss of the object; the .su files give each
  function's own stack frame;
* the design is linked with a minimal ``main`` against newlib's libm and libgcc
  (``--specs=nosys.specs --gc-sections``): the image size minus that of the same ``main``
  without the controller is what the controller costs in flash and RAM, libm included; the
  worst-case stack of the step, libm and the soft-float helpers included, is the deepest path
  of the call graph read from the image's disassembly (each function's pushes and ``sub sp``);
* the calls of the step to the soft-float double helpers (``__aeabi_d*``) are counted: the
  M4F's FPU is single precision, so every double operation is a library call.

It prints the tables and rewrites the part of ``docs/embedded.md`` between
``<!-- cross:begin -->`` and ``<!-- cross:end -->``.  A missing tool is an error (exit 2) that
says how to get it (``make cross`` installs them); a failed build exits 1.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from pt_codegen.reports.docblock import replace_block
from pt_codegen.toolchain.build import SINGLE_FLAGS as SINGLE, STRICT_FLAGS as STRICT  # the header's flags

ROOT = Path(__file__).resolve().parent.parent
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
OPT = ["-O2"]
NEWLIB_INCLUDE = Path("/usr/lib/arm-none-eabi/include")
BEGIN, END = "<!-- cross:begin -->", "<!-- cross:end -->"
HOW = {
    "arm-none-eabi-gcc": "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi (make cross does it)",
    "arm-none-eabi-size": "apt-get install binutils-arm-none-eabi (comes with gcc-arm-none-eabi)",
    "arm-none-eabi-objdump": "apt-get install binutils-arm-none-eabi (comes with gcc-arm-none-eabi)",
    "clang": "apt-get install clang (make cross does it)",
    "gcc": "apt-get install gcc",
    "newlib": "apt-get install libnewlib-arm-none-eabi (make cross does it)",
}


class ToolMissing(RuntimeError):
    """A compiler, binutils or the newlib headers are not installed."""


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        raise ToolMissing(f"{tool} not found: {HOW[tool]}")
    return path


def version(tool: str) -> str:
    res = subprocess.run([tool, "--version"], capture_output=True, text=True)
    return (res.stdout or res.stderr).strip().splitlines()[0]


def run(cmd: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)


def manifest(gen_dir: Path) -> dict:
    return json.loads((gen_dir / "manifest.json").read_text(encoding="utf-8"))


def strict_for(m: dict) -> list[str]:
    return STRICT + (SINGLE if m["precision"] == "float" else [])


def compile_c(cmd: list[str], where: str) -> None:
    """Run a compile; any diagnostic (a warning is an error under -Werror anyway) fails it."""
    res = run(cmd)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{where}: {' '.join(cmd)}\n{res.stderr}")


def berkeley_size(size_tool: str, path: Path) -> tuple[int, int, int]:
    """(.text incl. read-only data, .data, .bss) as arm-none-eabi-size prints them."""
    out = run([size_tool, str(path)]).stdout.splitlines()[1].split()
    return int(out[0]), int(out[1]), int(out[2])


def stack_usage(su: Path) -> dict[str, tuple[int, str]]:
    """function -> (bytes, qualifier) from a -fstack-usage file."""
    res = {}
    for line in su.read_text(encoding="utf-8").splitlines():
        where, size, kind = line.rsplit("\t", 2)
        res[where.rsplit(":", 1)[1]] = (int(size), kind)
    return res


_FUNC = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_INSN = re.compile(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$")


@dataclass
class Function:
    name: str
    start: int
    frame: int = 0  # bytes pushed or subtracted from sp (all paths summed: an upper bound)
    calls: set[str] = field(default_factory=set)
    indirect: bool = False


def _reglist_bytes(args: str, word: int) -> int:
    regs = 0
    for part in re.search(r"\{([^}]*)\}", args).group(1).split(","):
        part = part.strip()
        if "-" in part:
            a, b = part.split("-")
            regs += int(b[1:]) - int(a[1:]) + 1
        elif part:
            regs += 1
    return regs * word


def call_graph(objdump: str, elf: Path) -> dict[str, Function]:
    """Each function's stack frame and direct callees, from the disassembly of ``elf``."""
    text = run([objdump, "-d", "--no-show-raw-insn", str(elf)]).stdout
    funcs: dict[str, Function] = {}
    by_addr: dict[int, str] = {}
    cur: Function | None = None
    pending: list[tuple[Function, int]] = []
    for line in text.splitlines():
        m = _FUNC.match(line)
        if m:
            cur = Function(m.group(2), int(m.group(1), 16))
            funcs[cur.name] = cur
            by_addr[cur.start] = cur.name
            continue
        m = _INSN.match(line)
        if not m or cur is None:
            continue
        op, args = m.group(2), m.group(3)
        if op in ("push", "push.w") or (op in ("stmdb", "stmdb.w") and args.startswith("sp!")):
            cur.frame += _reglist_bytes(args, 4)
        elif op == "vpush" or (op == "vstmdb" and args.startswith("sp!")):
            cur.frame += _reglist_bytes(args, 8 if "d" in args.split("{")[1][:2] else 4)
        elif op in ("sub", "sub.w", "subw") and re.match(r"sp,\s*(sp,\s*)?#", args):
            cur.frame += int(re.search(r"#(\d+)", args).group(1))
        elif op in ("bl", "blx") and "<" in args:
            cur.calls.add(re.search(r"<([^>+]+)", args).group(1))
        elif op in ("blx", "bx") and re.match(r"r\d|ip", args) and op == "blx":
            cur.indirect = True
        elif op in ("b", "b.w", "b.n") and "<" in args:
            target = re.search(r"<([^>]+)>", args).group(1)
            if "+" not in target and target != cur.name:  # a tail call to another function
                pending.append((cur, int(args.split()[0], 16)))
    for f, addr in pending:
        if addr in by_addr:
            f.calls.add(by_addr[addr])
    return funcs


def worst_stack(funcs: dict[str, Function], root: str) -> tuple[int, list[str], bool]:
    """Deepest stack from ``root`` over direct calls: (bytes, path, any indirect call seen)."""
    memo: dict[str, tuple[int, list[str], bool]] = {}

    def visit(name: str, active: frozenset) -> tuple[int, list[str], bool]:
        if name in memo:
            return memo[name]
        f = funcs.get(name)
        if f is None:
            return 0, [name + "?"], True
        if name in active:
            raise RuntimeError(f"recursion through {name}: no static bound")
        best, path, indirect = 0, [], f.indirect
        for c in sorted(f.calls):
            d, p, ind = visit(c, active | {name})
            indirect |= ind
            if d > best:
                best, path = d, p
        memo[name] = (f.frame + best, [name] + path, indirect)
        return memo[name]

    return visit(root, frozenset())


def _calls_from(objdump: str, obj: Path, func: str) -> list[str]:
    """Call sites of ``func`` and of every function of ``obj`` it reaches (the generated file's own
    static functions: the out-of-line parameter check, the elementary functions), each counted
    once per site; the calls into those own functions are left out."""
    text = run([objdump, "-dr", "--no-show-raw-insn", str(obj)]).stdout
    bodies = dict(re.findall(r"^[0-9a-f]+ <([^>]+)>:\n(.*?)(?=\n\n|\Z)", text, re.S | re.M))
    seen, todo, calls = set(), [func], []
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for c in re.findall(r"R_ARM_THM_CALL\s+(\S+)", bodies[name]):
            if c in bodies:
                todo.append(c)
            else:
                calls.append(c)
    return calls


def soft_double_calls(objdump: str, obj: Path, func: str) -> Counter:
    """Calls of ``func`` (and of the object's functions it calls) to libgcc's double helpers
    (__aeabi_d*, *df*)."""
    calls = _calls_from(objdump, obj, func)
    return Counter(c for c in calls if c.startswith("__aeabi_") and ("d" in c[8:9] or c.endswith("2d")))


def libm_calls(objdump: str, obj: Path, func: str) -> Counter:
    """Calls of ``func`` (and of the object's functions it calls) to the C library."""
    return Counter(c for c in _calls_from(objdump, obj, func) if not c.startswith("__"))


MAIN = """/* Written by tools/cross_report.py: the smallest program that keeps the controller. */
#include "{header}"
volatile double source, sink;
int main(void)
{{
#if WITH_CONTROLLER
    {st} st;
    {pa} p = {default};
    {inp} in;
    {out} out;
    {init}(&st, &p);
    for (;;) {{
{fill}
        (void){step}(&st, &p, &in, &out);
        sink = out.u;
    }}
#else
    for (;;) {{
        sink = source;
    }}
#endif
}}
"""


def write_main(gen_dir: Path, build: Path) -> Path:
    m = manifest(gen_dir)
    s = m["structs"]
    fill = "\n".join(f"        in.{f['name']} = source;" for f in s["input"]["fields"])
    text = MAIN.format(header=m["files"]["header"], st=s["state"]["type"], pa=s["params"]["type"],
                       default=s["params"]["default"], inp=s["input"]["type"], out=s["output"]["type"],
                       init=m["functions"]["init"], step=m["functions"]["step"], fill=fill)
    path = build / "main.c"
    path.write_text(text.replace("volatile double", "volatile float") if m["precision"] == "float" else text)
    return path


@dataclass
class Row:
    design: str
    precision: str
    compiler: str
    text: int
    data: int
    bss: int
    step_frame: int
    init_frame: int
    image: tuple[int, int, int] | None = None
    baseline: tuple[int, int, int] | None = None
    worst: int | None = None
    worst_path: list[str] = field(default_factory=list)
    indirect: bool = False
    soft: Counter = field(default_factory=Counter)
    libm: Counter = field(default_factory=Counter)


def report_design(gen_dir: Path, build: Path, tools: dict[str, str]) -> list[Row]:
    m = manifest(gen_dir)
    src = gen_dir / m["files"]["source"]
    step, init = m["functions"]["step"], m["functions"]["init"]
    flags = strict_for(m)
    rows = []
    for host in ("gcc", "clang"):
        compile_c([tools[host], *flags, *OPT, "-c", str(src), "-o", str(build / f"host_{host}.o")], f"{gen_dir.name} host {host}")
    # Cortex-M4F, gcc (newlib) and clang
    arm_cmds = {
        "arm-none-eabi-gcc": [tools["arm-none-eabi-gcc"], *M4F],
        "clang --target=arm-none-eabi": [tools["clang"], "--target=arm-none-eabi", *M4F, "-isystem", str(NEWLIB_INCLUDE)],
    }
    for label, cc in arm_cmds.items():
        tag = "gcc" if label.startswith("arm") else "clang"
        obj = build / f"m4_{tag}.o"
        compile_c([*cc, *flags, *OPT, "-fstack-usage", "-ffunction-sections", "-fdata-sections", "-c", str(src), "-o", str(obj)],
                  f"{gen_dir.name} {label}")
        su = stack_usage(obj.with_suffix(".su"))
        text, data, bss = berkeley_size(tools["arm-none-eabi-size"], obj)
        row = Row(gen_dir.name, m["precision"], label, text, data, bss, su[step][0], su[init][0])
        row.soft = soft_double_calls(tools["arm-none-eabi-objdump"], obj, step)
        row.libm = libm_calls(tools["arm-none-eabi-objdump"], obj, step)
        if tag == "gcc":
            main = write_main(gen_dir, build)
            images = {}
            for with_ctrl in (1, 0):
                mo = build / f"main{with_ctrl}.o"
                compile_c([*cc, *OPT, "-ffunction-sections", "-fdata-sections", f"-DWITH_CONTROLLER={with_ctrl}",
                           f"-I{gen_dir}", "-c", str(main), "-o", str(mo)], f"{gen_dir.name} main")
                elf = build / f"image{with_ctrl}.elf"
                objs = [str(mo)] + ([str(obj)] if with_ctrl else [])
                res = run([*cc, *OPT, "--specs=nosys.specs", "-Wl,--gc-sections", *objs, "-lm", "-o", str(elf)])
                if res.returncode != 0:
                    raise RuntimeError(f"{gen_dir.name}: link failed:\n{res.stderr}")
                images[with_ctrl] = berkeley_size(tools["arm-none-eabi-size"], elf)
            row.image, row.baseline = images[1], images[0]
            funcs = call_graph(tools["arm-none-eabi-objdump"], build / "image1.elf")
            if funcs[step].frame != row.step_frame:  # the disassembly reading must agree with gcc's own figure
                raise RuntimeError(f"{gen_dir.name}: stack frame of {step} read from the disassembly "
                                   f"({funcs[step].frame} B) differs from -fstack-usage ({row.step_frame} B)")
            row.worst, row.worst_path, row.indirect = worst_stack(funcs, step)
        rows.append(row)
    return rows


def tables(rows: list[Row], header: list[str]) -> str:
    out = ["Tools:", "", *header, "",
           f"Flags: `{' '.join(M4F + OPT)}` plus `{' '.join(STRICT)}` (and `{' '.join(SINGLE)}` for float designs), "
           "`-fstack-usage -ffunction-sections -fdata-sections`. Every design also compiles clean for the host with gcc and "
           "clang under the same strict flags.", "",
           "Object of the design alone (`arm-none-eabi-size`; .text includes the constants), own stack frames (`.su`):", "",
           "| design | precision | compiler | .text | .data | .bss | step frame [B] | init frame [B] |",
           "|---|---|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append(f"| {r.design} | {r.precision} | {r.compiler} | {r.text} | {r.data} | {r.bss} | {r.step_frame} | {r.init_frame} |")
    out += ["", "Linked with newlib's libm and libgcc (arm-none-eabi-gcc, `--specs=nosys.specs -Wl,--gc-sections`): what the "
            "controller adds to a minimal program, and the worst-case stack of one step including everything it calls "
            "(call graph of the image; each function's pushes and `sub sp` summed over all its paths, so an upper bound):", "",
            "| design | added .text | added .data | added .bss | worst-case stack of step [B] | deepest path |",
            "|---|---:|---:|---:|---:|---|"]
    for r in rows:
        if r.image is None:
            continue
        d = [a - b for a, b in zip(r.image, r.baseline)]
        note = " (an indirect call below: bound incomplete)" if r.indirect else ""
        out.append(f"| {r.design} | {d[0]} | {d[1]} | {d[2]} | {r.worst}{note} | {' > '.join(r.worst_path)} |")
    out += ["", "Calls made by one step (arm-none-eabi-gcc object; call sites, not executions): libm, and libgcc's "
            "soft-float double helpers:", "", "| design | compiler | libm | soft-float double helpers | total helper call sites |",
            "|---|---|---|---|---:|"]
    for r in rows:
        libm = ", ".join(f"{k} {v}" for k, v in sorted(r.libm.items())) or "-"
        soft = ", ".join(f"{k} {v}" for k, v in sorted(r.soft.items())) or "none"
        out.append(f"| {r.design} | {r.compiler} | {libm} | {soft} | {sum(r.soft.values())} |")
    return "\n".join(out) + "\n"




def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "embedded.md")
    ap.add_argument("--no-doc", action="store_true")
    args = ap.parse_args(argv)
    try:
        tools = {t: need(t) for t in ("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump", "clang", "gcc")}
        if not (NEWLIB_INCLUDE / "math.h").is_file():
            raise ToolMissing(f"newlib headers not found in {NEWLIB_INCLUDE}: {HOW['newlib']}")
    except ToolMissing as exc:
        print(f"cross: error: {exc}", file=sys.stderr)
        return 2
    header = [f"- {version(tools[t])}" for t in ("arm-none-eabi-gcc", "clang", "gcc")]
    designs = sorted(p for p in args.generated.iterdir() if (p / "manifest.json").is_file())
    if not designs:
        print(f"cross: error: no generated designs under {args.generated}", file=sys.stderr)
        return 1
    rows: list[Row] = []
    try:
        with tempfile.TemporaryDirectory(prefix="ptc-cross-") as tmp:
            for d in designs:
                build = Path(tmp) / d.name
                build.mkdir()
                rows += report_design(d, build, tools)
                print(f"  {d.name}: built (host gcc, host clang, arm-none-eabi-gcc, clang --target=arm-none-eabi)", flush=True)
    except RuntimeError as exc:
        print(f"cross: FAILED: {exc}", file=sys.stderr)
        return 1
    section = tables(rows, header)
    print()
    print(section)
    if not args.no_doc:
        replace_block(args.doc, BEGIN, END, section, "Embedded builds")
        print(f"updated {args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
