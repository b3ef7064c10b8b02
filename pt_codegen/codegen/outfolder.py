"""One rule for every output a command writes: nothing the user made is overwritten.

Use :func:`output_folder` for a folder of outputs and :func:`output_file` for one file::

    with output_folder(args.out, "--out") as out:      # refused here, before any work, if not ours
        out.write_text("report.md", text)               # temporary file, then one move
        with out.temp_path("fig.png") as tmp:           # for writers that want a path
            fig.savefig(tmp)
        with out.open("results.csv", "w") as fh:         # a stream, moved into place when closed
            fh.write(...)
        with out.open("rows.csv", keep_on_error=True) as fh:  # kept (so far) even if the run is cut short
            ...

* **Ownership.**  A folder is written only when it is new, empty, or made by pt-codegen: it
  holds :data:`MARKER` (``.pt-codegen.json``: ``{"generated_by": "pt-codegen", "files": [...]}``)
  and nothing that marker does not list (sub-folders included, names relative with ``/``).
  Anything else is refused with one line naming the file (:class:`OutputError`, exit 2); nothing
  is deleted.  The marker lists a file before the file is moved into place, so a killed run
  leaves a folder that is still ours.
* **One writer.**  :data:`LOCK` (``.pt-codegen.lock``) is created with ``O_EXCL`` and held with
  ``fcntl.flock`` for the whole run; a second writer is refused.  A lock left by a killed run
  (its flock gone with the process) is taken over; the lock file is removed at the end.
* **Temporaries** are made by :mod:`tempfile` in the target folder (names no user holds) and
  removed on any failure.  A full disk or any other OSError names the file.
* **Resolution first.**  The path is resolved (symbolic-link loops, a file in the way, a parent
  that is a file) when the context is entered, i.e. before the command does its work.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Callable, Iterator

from pt_codegen.codegen.outdir import MARK, MARK_KEY, OutputError
from pt_codegen.core.spec import shown

MARKER = ".pt-codegen.json"
LOCK = ".pt-codegen.lock"
_TMP_PREFIX = ".ptc-"
_LOCK_TEXT = b"pt-codegen lock"


def _q(path: object) -> str:
    """A path for a message: quoted, control characters escaped."""
    return f"'{shown(path, None)}'"


def _os_error(exc: OSError, path: Path, temp: Path | None = None) -> OutputError:
    """An OSError as one line naming the file (ENOSPC included): ``path`` when the error names
    no file or the temporary ``temp`` written for it."""
    name = exc.filename if exc.filename is not None and (temp is None or str(exc.filename) != str(temp)) else path
    return OutputError(f"cannot write {_q(name)}: {exc.strerror or exc}")


def resolve(path: str | Path, option: str, want_dir: bool) -> Path:
    """``path`` made absolute with its symbolic links resolved; refused (one line naming
    ``option`` and the path) for a loop, a parent that is not a folder, or -- as ``want_dir``
    says -- a file where a folder is wanted or a folder where a file is wanted."""
    p = Path(path)
    if str(path) == "":
        raise OutputError(f"{option}: an empty path")
    real = Path(os.path.realpath(p))
    try:
        os.stat(real)
    except (FileNotFoundError, NotADirectoryError):
        pass  # a parent that is a file is named below
    except OSError as exc:
        why = "a loop of symbolic links" if exc.errno == errno.ELOOP else (exc.strerror or str(exc))
        raise OutputError(f"{option} {_q(p)}: {why}") from None
    anc = real.parent
    while not os.path.lexists(anc):
        anc = anc.parent
    if not anc.is_dir():
        raise OutputError(f"{option} {_q(p)}: {_q(anc)} is a file, not a folder")
    if real.exists() and real.is_dir() != want_dir:
        what = "is a file; a folder is wanted" if want_dir else "is a folder; a file is wanted"
        raise OutputError(f"{option} {_q(p)}: {what}")
    return real


@contextmanager
def locked(lock: Path, what: str) -> Iterator[None]:
    """Hold ``lock`` (created with O_EXCL, flock'ed) for the block; refuse when another
    pt-codegen run holds it.  A lock whose holder is gone (no flock) is taken over."""
    fd = -1
    for _ in range(20):
        created = True
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_RDWR | os.O_NOFOLLOW, 0o666)
        except FileExistsError:
            created = False
            try:
                fd = os.open(lock, os.O_RDWR | os.O_NOFOLLOW)
            except FileNotFoundError:
                continue  # released meanwhile: try to create it again
            except OSError as exc:
                raise OutputError(f"{_q(lock)} exists and cannot be opened ({exc.strerror}); it is not "
                                  "pt-codegen's lock: move it away") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{_q(what)} is being written by another pt-codegen run (it holds {_q(lock)}); "
                              "wait for it or choose another output") from None
        text = b"" if created else os.pread(fd, 64, 0)
        if not created and not text.startswith(_LOCK_TEXT):
            os.close(fd)
            if not text:  # another run made it a moment ago and has not flock'ed it yet (or a stale empty file)
                raise OutputError(f"{_q(what)} is being written by another pt-codegen run (it is making {_q(lock)}; "
                                  "if no other run is, the empty file is stale: remove it)")
            raise OutputError(f"{_q(lock)} exists and is not a pt-codegen lock; refusing to touch it: move it away")
        try:
            same = os.stat(lock, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed it between our open and our flock: start again
        fd = -1
    if fd < 0:
        raise OutputError(f"{_q(lock)}: cannot take the lock")
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, _LOCK_TEXT + f" {os.getpid()}\n".encode(), 0)
        yield
    finally:
        try:
            os.unlink(lock)
        finally:
            os.close(fd)


def _listing(folder: Path) -> set[str] | None:
    """The names the marker of ``folder`` lists; None when it has no valid marker."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get(MARK_KEY) != MARK or not isinstance(data.get("files"), list):
        return None
    return {n for n in data["files"] if isinstance(n, str)}


def _entries(folder: Path, prefix: str = "") -> list[tuple[str, Path]]:
    """(relative name, path) of every file and folder under ``folder``; folders end in '/'."""
    out = []
    for p in sorted(folder.iterdir()):
        name = prefix + p.name
        if p.is_dir() and not p.is_symlink():
            out.append((name + "/", p))
            out += _entries(p, name + "/")
        else:
            out.append((name, p))
    return out


def check_owned(folder: Path, option: str) -> set[str]:
    """The files of ``folder`` when pt-codegen may write there (new, empty, or marked and
    holding only what the marker lists), else :class:`OutputError` naming the first other file."""
    if not os.path.lexists(folder):
        return set()
    entries = [(n, p) for n, p in _entries(folder) if n not in (MARKER, LOCK)]
    if not entries:
        return set()
    listed = _listing(folder)
    if listed is None:
        raise OutputError(f"{option} {_q(folder)} holds files pt-codegen did not make ({_q(entries[0][1])}; no "
                          f"{MARKER} naming pt-codegen); refusing to write into it: choose a new or empty folder")
    dirs = {n.rsplit("/", 1)[0] + "/" for n in listed if "/" in n}
    for name, p in entries:
        ok = (name in dirs) if name.endswith("/") else (name in listed and p.is_file() and not p.is_symlink())
        if not ok:
            raise OutputError(f"{option} {_q(folder)}: {_q(p)} was not written by pt-codegen (its {MARKER} does not "
                              "list it); refusing to write into the folder: move it out or choose another folder")
    return {n for n, _ in entries if not n.endswith("/")}


class OutputFolder:
    """A folder being written under the rule of this module (see :func:`output_folder`)."""

    def __init__(self, root: Path, files: set[str]) -> None:
        self.root = root
        self.files = set(files)

    def path(self, name: str) -> Path:
        """The final path of ``name`` (relative, '/'-separated) in the folder."""
        parts = name.split("/")
        if any(s in ("", ".", "..") for s in parts) or name in (MARKER, LOCK):
            raise ValueError(f"not a plain relative name: {name!r}")
        return self.root.joinpath(*parts)

    def _list(self, name: str) -> None:
        """Add ``name`` to the marker (written atomically) before the file appears."""
        if name in self.files and (self.root / MARKER).is_file():
            return
        self.files.add(name)
        text = json.dumps({MARK_KEY: MARK, "files": sorted(self.files)}, indent=2) + "\n"
        with self._temp(self.root / MARKER) as tmp:
            tmp.write_text(text, encoding="utf-8")

    @contextmanager
    def _temp(self, final: Path, keep_on_error: bool = False) -> Iterator[Path]:
        """A temporary file beside ``final``, moved onto it when the block succeeds (and, with
        ``keep_on_error``, when it fails too: what was written so far is kept)."""
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=_TMP_PREFIX, suffix=".tmp", dir=final.parent)
            os.close(fd)
        except OSError as exc:
            raise _os_error(exc, final) from None
        tmp = Path(name)
        try:
            try:
                try:
                    yield tmp
                except BaseException:
                    if keep_on_error:
                        self._place(tmp, final)
                    raise
                self._place(tmp, final)
            except OSError as exc:
                raise _os_error(exc, final, tmp) from None
        finally:
            if os.path.lexists(tmp):
                os.unlink(tmp)

    @staticmethod
    def _place(tmp: Path, final: Path) -> None:
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, final)

    @contextmanager
    def temp_path(self, name: str, keep_on_error: bool = False) -> Iterator[Path]:
        """A temporary path to write ``name`` through; moved into place when the block succeeds
        (with ``keep_on_error`` also when it raises, e.g. the finished rows of an interrupted run)."""
        final = self.path(name)
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _os_error(exc, final.parent) from None
        self._list(name)
        with self._temp(final, keep_on_error) as tmp:
            yield tmp

    @contextmanager
    def open(self, name: str, mode: str = "w", keep_on_error: bool = False, **kw) -> Iterator[IO]:
        """``name`` opened for writing (``mode`` "w" or "wb"); in place when the block ends
        (``keep_on_error``: as for :meth:`temp_path`)."""
        with self.temp_path(name, keep_on_error) as tmp:
            try:
                with open(tmp, mode, **kw) as fh:
                    yield fh
            except OSError as exc:
                raise _os_error(exc, self.path(name)) from None

    def write_text(self, name: str, text: str) -> Path:
        """Write ``text`` (UTF-8) as ``name``; returns its path."""
        with self.open(name, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        return self.path(name)

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write ``data`` as ``name``; returns its path."""
        with self.open(name, "wb") as fh:
            fh.write(data)
        return self.path(name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def made_folder(folder: Path) -> Iterator[None]:
    """``folder`` and its missing parents made for the block; those it made are removed again
    (when still empty) if the block fails or writes nothing, so a refused run leaves no trace."""
    missing = [p for p in (folder, *folder.parents) if not os.path.lexists(p)]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _os_error(exc, folder) from None
    try:
        yield
    finally:
        for p in missing:  # deepest first
            try:
                p.rmdir()
            except OSError:
                break  # not empty (the run wrote into it) or not ours to remove


@contextmanager
def output_folder(path: str | Path, option: str = "--out") -> Iterator[OutputFolder]:
    """Resolve, check and lock the output folder ``path`` (see the module docstring); yields an
    :class:`OutputFolder`.  ``option`` names the option in messages."""
    root = resolve(path, option, want_dir=True)
    if not os.path.lexists(root / LOCK):  # with a lock there, the lock says who is writing (below)
        check_owned(root, option)
    with made_folder(root), locked(root / LOCK, str(path)):
        yield OutputFolder(root, check_owned(root, option))


@contextmanager
def output_file(path: str | Path, option: str, force: bool = False,
                ours: Callable[[Path], bool] | None = None) -> Iterator[Path]:
    """Resolve and lock the single output file ``path``; yields a temporary path in its folder
    that is moved onto ``path`` when the block succeeds (removed otherwise).  An existing file
    is replaced only with ``force`` or when ``ours(path)`` says pt-codegen wrote it; a folder
    or anything but a regular file never is."""
    final = resolve(path, option, want_dir=False)
    if os.path.lexists(final):
        if not final.is_file():
            raise OutputError(f"{option} {_q(path)}: exists and is not a regular file; refusing to replace it")
        if not (force or (ours is not None and ours(final))):
            how = "pass --force to replace it" if ours is None else "and was not written by pt-codegen; refusing to replace it"
            raise OutputError(f"{option} {_q(path)}: exists ({how})")
    with made_folder(final.parent), locked(final.with_name(f".{final.name}.lock"), str(path)):
        with OutputFolder(final.parent, set())._temp(final) as tmp:
            yield tmp
