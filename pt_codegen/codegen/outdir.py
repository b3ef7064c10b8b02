"""The output folder of ``generate``: written atomically, and only ever a folder pt-codegen made.

* **Ownership.**  Every manifest written here carries ``"generated_by": "pt-codegen"``.  An
  existing ``<out>/<name>`` is replaced only when it is a real folder (not a symbolic link, not
  a file) whose manifest carries that mark and which holds nothing but the files that manifest
  lists (and the bytecode cache of its Python reference).  Anything else -- a user's folder that
  happens to share the design's name, a note the user put into a generated folder -- is refused
  with a message, never deleted.
* **Atomicity.**  The files go to a fresh temporary folder beside the target; the old folder is
  moved aside to ``.<name>.old``, the new one moved in, then the old one's files (only those
  it was verified to hold) are deleted.  On any failure the temporary folder is removed and the
  old folder, if already moved aside, is moved back.  A process killed between the two moves
  leaves ``.<name>.old`` and no target: the next call puts it back first (when it is ours).
* **Permissions.**  New folders are made with ``os.mkdir(path, 0o777)``, so they follow the
  umask, as the files do.
"""
from __future__ import annotations

import json
import os
import secrets
import shutil
import stat
from pathlib import Path

from pt_codegen.core.spec import DesignError, shown

MARK_KEY = "generated_by"
MARK = "pt-codegen"
MANIFEST = "manifest.json"


class OutputError(DesignError):
    """An output folder that cannot or may not be written; the message says which and why."""


def mark_manifest(text: str) -> str:
    """The manifest's JSON text with the ownership mark as its first key (same formatting; the
    emitter's manifest carries it already, so this changes nothing for pt-codegen's own)."""
    data = json.loads(text)
    return json.dumps({MARK_KEY: MARK, **{k: v for k, v in data.items() if k != MARK_KEY}}, indent=2) + "\n"


def prepared(files: dict[str, str]) -> dict[str, str]:
    """The files exactly as :func:`write_generated` writes them (the manifest marked)."""
    return {n: (mark_manifest(t) if n == MANIFEST else t) for n, t in files.items()}


def _listed(folder: Path) -> set[str] | None:
    """The entries a pt-codegen folder may hold, from its marked manifest; None when unmarked."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get(MARK_KEY) != MARK or not isinstance(data.get("files"), dict):
        return None
    names = {n for n in data["files"].values() if isinstance(n, str) and Path(n).name == n}
    return names | {MANIFEST}


def _pycache_ours(folder: Path, names: set[str]) -> bool:
    """True when ``folder/__pycache__`` holds only bytecode of the folder's own Python files."""
    stems = {Path(n).stem for n in names if n.endswith(".py")}
    cache = folder / "__pycache__"
    if cache.is_symlink() or not cache.is_dir():
        return False
    return all(p.is_file() and not p.is_symlink() and p.suffix == ".pyc" and p.name.split(".")[0] in stems
               for p in cache.iterdir())


def owned_entries(folder: Path) -> list[Path]:
    """Every entry of ``folder`` when pt-codegen made it all (see module docstring), else raise
    :class:`OutputError` saying why the folder may not be replaced."""
    how = "choose another --out or design.name, or move it away yourself"
    if folder.is_symlink():
        raise OutputError(f"'{shown(folder, None)}' is a symbolic link; pt-codegen replaces only a folder it made itself ({how})")
    if not folder.is_dir():
        raise OutputError(f"'{shown(folder, None)}' exists and is not a folder; pt-codegen replaces only a folder it made itself ({how})")
    names = _listed(folder)
    if names is None:
        raise OutputError(f"'{shown(folder, None)}' exists and was not made by pt-codegen (no {MANIFEST} marked "
                          f"\"{MARK_KEY}\": \"{MARK}\"); refusing to replace it ({how})")
    entries = sorted(folder.iterdir())
    foreign = [p.name for p in entries if not (
        (p.name in names and p.is_file() and not p.is_symlink())
        or (p.name == "__pycache__" and _pycache_ours(folder, names)))]
    if foreign:
        raise OutputError(f"'{shown(folder, None)}' holds files pt-codegen did not write ({shown(', '.join(foreign))}); "
                          "refusing to regenerate over them (pt-codegen never deletes a file it did not make): move them out")
    return entries


def _remove_owned(folder: Path, entries: list[Path]) -> None:
    """Delete exactly ``entries`` (checked by :func:`owned_entries`) and then the empty folder."""
    for p in entries:
        if p.name == "__pycache__":
            for q in p.iterdir():
                q.unlink()
            p.rmdir()
        else:
            p.unlink()
    folder.rmdir()  # fails, keeping the folder, if anything appeared meanwhile


def _recover(target: Path, old: Path) -> None:
    """Finish or undo an interrupted earlier swap (only on folders that are ours)."""
    if not os.path.lexists(old):
        return
    if not os.path.lexists(target):
        owned_entries(old)
        os.replace(old, target)  # killed between the two moves: put the previous output back
    else:
        _remove_owned(old, owned_entries(old))  # killed before the old one was deleted


def _fresh_folder(parent: Path, name: str) -> Path:
    """A new empty folder beside the target, made with mode 0o777 so the umask applies."""
    for _ in range(100):
        tmp = parent / f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            os.mkdir(tmp, 0o777)
            return tmp
        except FileExistsError:
            continue
    raise OutputError(f"'{shown(parent, None)}': cannot make a temporary folder")


def _write_files(files: dict[str, str], tmp: Path) -> None:
    for name, text in files.items():
        (tmp / name).write_text(text, encoding="utf-8")


def _swap(tmp: Path, target: Path, old: Path, entries: list[Path] | None) -> None:
    """Move ``tmp`` into place; the old target (``entries`` not None) goes aside, then away."""
    if entries is None:
        os.replace(tmp, target)
        return
    os.replace(target, old)
    try:
        os.replace(tmp, target)
    except BaseException:
        os.replace(old, target)
        raise
    _remove_owned(old, [old / p.name for p in entries])


def write_generated(files: dict[str, str], target: str | Path) -> Path:
    """Write ``files`` (name -> text; ``manifest.json`` among them) as the folder ``target``.

    Refuses (:class:`OutputError`, nothing changed) a target that is not a folder pt-codegen
    made; a failure while writing leaves the previous folder as it was and no temporary behind.
    """
    target = Path(target)
    parent = target.parent
    try:
        if not parent.is_dir():
            parent.mkdir(parents=True, exist_ok=True)
        old = parent / f".{target.name}.old"
        _recover(target, old)
        for name in files:
            if Path(name).name != name or name in ("", ".", ".."):
                raise ValueError(f"refusing to write {name!r}: not a plain file name")
        files = prepared(files)
        entries = owned_entries(target) if os.path.lexists(target) else None
        tmp = _fresh_folder(parent, target.name)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"cannot write into '{shown(exc.filename or parent, None)}': {exc.strerror or exc}") from None
    try:
        _write_files(files, tmp)
        _swap(tmp, target, old, entries)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write '{shown(target, None)}': {exc.strerror or exc}; the previous output, if any, "
                              "is unchanged") from exc
        raise
    return target


def write_file(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8) to ``path``: atomically (a temporary file beside it, then one move) for a
    regular file or a new one; directly for anything else that exists (``/dev/stdout``, a pipe),
    which is never replaced.  OSError becomes :class:`OutputError` naming the file."""
    path = Path(path)
    data = data.encode("utf-8") if isinstance(data, str) else data
    try:
        st = os.stat(path)
        regular = stat.S_ISREG(st.st_mode)
    except FileNotFoundError:
        regular = True
    except OSError as exc:
        raise OutputError(f"cannot write '{shown(path, None)}': {exc.strerror}") from None
    try:
        if not regular:
            with open(path, "wb") as fh:
                fh.write(data)
            return
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            with open(tmp, "xb") as fh:
                fh.write(data)
            os.replace(tmp, path)
        except BaseException:
            if os.path.lexists(tmp):
                os.unlink(tmp)
            raise
    except OSError as exc:
        raise OutputError(f"cannot write '{shown(path, None)}': {exc.strerror or exc}") from None
