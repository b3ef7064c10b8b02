"""A persistent cache for symbolic derivations: what SymPy derives from a scheme's symbols
alone (the closed loop (28), the Lyapunov bounds, Lemma 2's constant) is the same in every
process, and deriving it takes seconds; ``generate``, ``conditions`` and every test process
would otherwise redo it.

:func:`derivation` wraps a function whose result depends only on its arguments and on the code:
the result is pickled under ``<tmp>/pt_codegen_derivations-<uid>/<code>/``, where ``<code>`` is
a hash of every source file of the package, so any change of the code starts a new cache.
Arguments are keyed by value, a module by the bytes of its source file (a module built in
memory is never cached on disk).  A file that cannot be read back
is derived again; a result that cannot be pickled is kept in memory only.  ``PT_CODEGEN_NO_CACHE=1``
turns the disk off (the in-memory cache stays)."""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import stat
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Callable, ContextManager, TypeVar

from pt_codegen.core.templates import templates_root

_PACKAGE = Path(__file__).resolve().parents[1]
R = TypeVar("R")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """sha256 of the package's sources, its data files (presets) and the templates (names and
    bytes, in sorted order): what a cached derivation or generated design may depend on."""
    h = hashlib.sha256()
    files = [*_PACKAGE.rglob("*.py"), *_PACKAGE.rglob("*.toml"), *templates_root().rglob("*.j2")]
    for f in sorted(files):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _folder() -> Path | None:
    """This user's cache folder for this code, or None when it is off or not safely ours."""
    if os.environ.get("PT_CODEGEN_NO_CACHE"):
        return None
    base = Path(tempfile.gettempdir()) / f"pt_codegen_derivations-{os.getuid()}"
    try:
        os.mkdir(base, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return None
    st = os.lstat(base)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
        return None  # someone else's folder, or readable by others: never load a pickle from it
    folder = base / code_fingerprint()[:16]
    folder.mkdir(mode=0o700, exist_ok=True)
    return folder


def module_source(mod: ModuleType) -> str | None:
    """A module by its name and the bytes of its source file; None for a module built in memory
    (a test's planted scheme)."""
    path = getattr(mod, "__file__", None)
    if not path or not Path(path).is_file():
        return None
    return f"module:{mod.__name__}:{hashlib.sha256(Path(path).read_bytes()).hexdigest()}"


def module_key(mod: ModuleType) -> str | None:
    """A module argument as :func:`module_source`, or None (never read from or written to disk)
    for a module built in memory and for one outside the package (a user's scheme: what it
    imports is not covered by the code hash)."""
    path = getattr(mod, "__file__", None)
    if not path or not Path(path).resolve().is_relative_to(_PACKAGE):
        return None
    return module_source(mod)


def _key(fn: Callable, args: tuple) -> str | None:
    """The text that names ``fn(*args)``'s result, or None when an argument cannot be keyed."""
    parts = []
    for a in args:
        part = module_key(a) if isinstance(a, ModuleType) else repr(a)
        if part is None:
            return None
        parts.append(part)
    return f"{fn.__module__}.{fn.__qualname__}(" + ", ".join(parts) + ")"


def _load(path: Path, context: Callable[[], ContextManager] | None) -> tuple[bool, object]:
    try:
        with open(path, "rb") as f, (context() if context else contextlib.nullcontext()):
            return True, pickle.load(f)  # noqa: S301 (our own folder, mode 0700, checked above)
    except Exception:  # noqa: BLE001 (a missing, damaged or stale file: derived again)
        return False, None


def _store(path: Path, result: object) -> None:
    try:
        blob = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PickleError, TypeError, AttributeError, RecursionError):
        return
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".part-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the whole file or none
    except OSError:
        Path(tmp).unlink(missing_ok=True)


def cached_on_disk(key: str | None, compute: Callable[[], R],
                   load_context: Callable[[], ContextManager] | None = None) -> R:
    """``compute()``, read from this user's cache folder when a process with the same code has
    stored it under ``key`` (any text naming the result; None: not cached).  ``load_context``
    wraps the unpickling (e.g. ``sympy.evaluate(False)`` for relations that must be rebuilt as
    they are)."""
    folder = _folder()
    if folder is None or key is None:
        return compute()
    path = folder / (hashlib.sha256(key.encode()).hexdigest()[:32] + ".pickle")
    ok, result = _load(path, load_context)
    if ok:
        return result
    result = compute()
    _store(path, result)
    return result


def derivation(fn: Callable[..., R]) -> Callable[..., R]:
    """``fn`` cached in memory and on disk (positional arguments only)."""
    @functools.lru_cache(maxsize=None)
    @functools.wraps(fn)
    def cached(*args: object) -> R:
        return cached_on_disk(_key(fn, args), lambda: fn(*args))

    return cached
