"""Reading and checking a generated folder's ``manifest.json`` before anything uses it.

``verify`` (and every loader of a generated folder) trusts the manifest for file names, struct
layouts and function names, and rebuilds the design from its ``design_values``.  A manifest that
is not what ``generate`` wrote is bad input (exit 2), which must not be mistaken for a failed
check (exit 1):

* :func:`read_manifest`: a JSON object with the keys and types the loaders read; file names
  plain (no ``/``, no ``..``) and present; the C prefix a C identifier;
* :func:`load_checked`: the design rebuilt and validated from ``design_values``, its step
  discretized, and the manifest compared key by key with the one ``generate`` writes for that
  design (an edited name, precision, discretization, function or struct field is named).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pt_codegen.core.spec import DesignError, shown

MANIFEST = "manifest.json"
_SHAPE: dict[str, type | tuple[type, ...]] = {
    "design": str, "preset": str, "name": str, "Ts": (int, float), "precision": str, "discretization": str,
    "files": dict, "functions": dict, "structs": dict, "design_values": dict, "constants": dict,
}
_FILES = ("header", "source", "python_reference")
_STRUCTS = ("state", "params", "input", "output")


class ManifestError(DesignError):
    """A manifest.json that is not what ``generate`` wrote; the message names file and key."""


def _where(gen_dir: Path) -> str:
    return f"'{shown(Path(gen_dir) / MANIFEST, None)}'"


def _require(cond: bool, where: str, key: str, what: str) -> None:
    if not cond:
        raise ManifestError(f"{where}: key '{key}' {what}; regenerate the folder with pt-codegen generate")


def _check_shape(m: Any, gen_dir: Path, where: str) -> None:
    _require(isinstance(m, dict), where, "(top level)", f"must be a JSON object, got {type(m).__name__}")
    for key, typ in _SHAPE.items():
        _require(key in m, where, key, "is missing")
        _require(isinstance(m[key], typ) and not isinstance(m[key], bool), where, key,
                 f"must be a {getattr(typ, '__name__', 'number')}, got {shown(repr(m[key]))}")
    from pt_codegen.design.design import check_prefix

    _require(check_prefix(m["name"]) is None, where, "name", f"= {shown(repr(m['name']))} is not a usable C prefix")
    for k in _FILES:
        name = m["files"].get(k)
        _require(isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name, where,
                 f"files.{k}", f"must be a plain file name, got {shown(repr(name))}")
        _require((Path(gen_dir) / name).is_file(), where, f"files.{k}", f"names '{shown(name)}', which is not in the folder")
    for k in ("init", "step", "check_params", "set_params"):
        _require(isinstance(m["functions"].get(k), str), where, f"functions.{k}", "must be a string")
    for k in _STRUCTS:
        s = m["structs"].get(k)
        _require(isinstance(s, dict) and isinstance(s.get("type"), str) and isinstance(s.get("fields"), list), where,
                 f"structs.{k}", "must be an object with 'type' and 'fields'")
        for i, f in enumerate(s["fields"]):
            _require(isinstance(f, dict) and isinstance(f.get("name"), str) and isinstance(f.get("type"), str), where,
                     f"structs.{k}.fields[{i}]", "must be an object with 'name' and 'type'")


def read_manifest(gen_dir: str | Path) -> dict:
    """The manifest of ``gen_dir``, checked for the keys and types its readers use."""
    gen_dir = Path(gen_dir)
    where = _where(gen_dir)
    path = gen_dir / MANIFEST
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ManifestError(f"'{shown(gen_dir, None)}': no {MANIFEST} (not a generated design folder)") from None
    except OSError as exc:
        raise ManifestError(f"{where}: cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ManifestError(f"{where}: is not UTF-8 text") from None
    if not text.strip():
        raise ManifestError(f"{where}: is empty; regenerate the folder with pt-codegen generate")
    try:
        m = json.loads(text)
    except ValueError as exc:
        raise ManifestError(f"{where}: is not valid JSON ({shown(exc)})") from None
    _check_shape(m, gen_dir, where)
    return m


def expected_manifest(design, prog) -> dict:
    """The manifest ``generate`` writes for ``design`` (ownership mark included)."""
    from pt_codegen.codegen.emit import CConfig, manifest

    return json.loads(json.dumps(manifest(prog, design, CConfig(precision=design.precision))))


def _first_difference(got: Any, want: Any, path: str) -> tuple[str, Any, Any] | None:
    if isinstance(got, dict) and isinstance(want, dict):
        for k in list(want) + [k for k in got if k not in want]:
            sub = f"{path}.{k}" if path else str(k)
            if k not in got or k not in want:
                return sub, got.get(k, "(missing)"), want.get(k, "(none)")
            if diff := _first_difference(got[k], want[k], sub):
                return diff
        return None
    if isinstance(got, list) and isinstance(want, list):
        for i, (a, b) in enumerate(zip(got, want)):
            if diff := _first_difference(a, b, f"{path}[{i}]"):
                return diff
        if len(got) != len(want):
            return f"{path}[{min(len(got), len(want))}]", "(missing)" if len(got) < len(want) else got[len(want)], \
                "(none)" if len(got) > len(want) else want[len(got)]
        return None
    same = got == want and type(got) is type(want) or (
        isinstance(got, (int, float)) and isinstance(want, (int, float)) and not isinstance(got, bool) and got == want)
    return None if same else (path, got, want)


def load_checked(gen_dir: str | Path):
    """(manifest, design, step program) of ``gen_dir``, or :class:`ManifestError` /
    :class:`DesignError` naming the key that is not what ``generate`` wrote."""
    from pt_codegen.design.design import design_from_values
    from pt_codegen.lowering.discretize import build_step

    gen_dir = Path(gen_dir)
    m = read_manifest(gen_dir)
    where = _where(gen_dir)
    design = design_from_values(m["design"], m["preset"], m["design_values"], f"{where} (design_values)")
    prog = build_step(design)
    if diff := _first_difference(m, expected_manifest(design, prog), ""):
        key, got, want = diff
        raise ManifestError(f"{where}: key '{shown(key)}' = {shown(repr(got))} does not match the design of its "
                            f"design_values (expected {shown(repr(want))}); regenerate the folder with pt-codegen generate")
    return m, design, prog
