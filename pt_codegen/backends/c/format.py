"""The generated C laid out by a pinned clang-format: the PyPI wheel ``clang-format`` (a
dependency in pyproject.toml, pinned to :data:`VERSION`) with the style committed beside the C
templates (``templates/c/.clang-format``: LLVM-based, 4 spaces, lines of at most 100 characters).

clang-format changes only white space and comment line breaks, never a token, so the formatted
file is the printed one to the compiler; a given version with a given style is deterministic
(no dependence on the hash seed, the date or the path: the text goes through stdin).
"""
from __future__ import annotations

import subprocess
from functools import lru_cache
from pt_codegen.core.templates import templates_dir

#: The clang-format release the wheel pin installs; another one may lay lines out differently.
VERSION = "19.1.7"
STYLE = templates_dir("c") / ".clang-format"
COLUMNS = 100


@lru_cache(maxsize=None)
def executable() -> str:
    """The wheel's clang-format binary, checked to be :data:`VERSION`."""
    try:
        import clang_format
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise RuntimeError(f"the clang-format wheel is missing: pip install clang-format=={VERSION}") from exc
    exe = clang_format._get_executable("clang-format")
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=True).stdout
    if f"version {VERSION}" not in out:
        raise RuntimeError(f"clang-format {VERSION} needed for a deterministic layout, found: {out.strip()}")
    return exe


def format_c(text: str, filename: str) -> str:
    """``text`` (the C file ``filename``) laid out by clang-format with :data:`STYLE`."""
    res = subprocess.run([executable(), f"--style=file:{STYLE}", f"--assume-filename={filename}"],
                         input=text, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"clang-format failed on {filename}: {res.stderr.strip()}")
    return res.stdout
