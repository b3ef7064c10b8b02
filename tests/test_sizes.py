"""No module over 400 lines and no function over 60 lines in the package and the tools
(docs/design.md): small modules with one job.  The check is run on a planted long function too,
so it can fail."""
from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

MAX_MODULE, MAX_FUNCTION = 400, 60


def oversized(paths: list[Path]) -> list[str]:
    """Modules over MAX_MODULE lines and functions over MAX_FUNCTION lines, as 'path[:line] name: n'."""
    out = []
    for p in paths:
        text = p.read_text(encoding="utf-8")
        if text.count("\n") > MAX_MODULE:
            out.append(f"{p}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION:
                    out.append(f"{p}:{node.lineno} {node.name}: {n} lines")
    return out


def test_modules_and_functions_are_small():
    files = sorted(f for d in ("pt_codegen", "tools") for f in (ROOT / d).rglob("*.py") if "__pycache__" not in f.parts)
    assert len(files) > 100
    assert oversized(files) == []


def test_size_check_can_fail(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION))
    planted = tmp_path / "planted.py"
    planted.write_text(f"def long():\n{body}\n    return 0\n")
    assert oversized([planted]) == [f"{planted}:1 long: {MAX_FUNCTION + 2} lines"]
