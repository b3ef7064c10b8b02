"""The registry of control schemes (observer + controller pairs): the one place that says which
schemes exist.  The design loader (choices, presets), the lowering (discretizations, laws), the
simulators and the gain conditions all read a scheme from here and nowhere else.

A scheme is a module that meets the contract of :mod:`.protocol` (required attributes, optional
hooks); every module is checked against it when it is registered, and a module that does not
meet it is one :class:`~.protocol.SchemeError` line naming the attribute.  Schemes come from:

* this package: :data:`BUILTIN` (a failed check there is a bug in pt-codegen);
* installed distributions: the entry point group :data:`ENTRY_POINT_GROUP` (``pt_codegen.schemes``),
  each entry naming a module (``leso_smc = my_package.leso_smc``);
* the environment variable :data:`ENV_VAR` (``PT_CODEGEN_SCHEMES``): scheme module files
  (``path/to/leso_smc.py``) or dotted module names, separated by ``os.pathsep``.  Child processes
  (Dask workers, the toolchain's children) inherit it, so they see the same registry.

The registry is read lazily, on the first lookup, so a user's module that fails its check is
reported by the command that needs it (exit 2), not at import time.  docs/adding-a-scheme.md.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from collections.abc import Iterator, Mapping
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType

from pt_codegen.model.schemes import fteso_csmc, pteso_ptsmc, spteso_ptnsmc
from pt_codegen.model.schemes.protocol import SchemeError, check_scheme, option

#: The schemes this package ships (the paper's scheme and its two baselines).
BUILTIN: tuple[ModuleType, ...] = (pteso_ptsmc, spteso_ptnsmc, fteso_csmc)
#: Entry point group of schemes from installed distributions.
ENTRY_POINT_GROUP = "pt_codegen.schemes"
#: Environment variable naming extra scheme modules (files or dotted names, separated by
#: ``os.pathsep``).
ENV_VAR = "PT_CODEGEN_SCHEMES"


def _load_file(path: Path, where: str) -> ModuleType:
    """Import a scheme module from a file, as ``pt_codegen_scheme_<stem>`` (picklable by name)."""
    if not path.is_file():
        raise SchemeError(f"{where}: no such file")
    name = f"pt_codegen_scheme_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise SchemeError(f"{where}: not a Python module (a scheme file ends in .py)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 -- a user's module: any failure is bad input, one line
        del sys.modules[name]
        raise SchemeError(f"{where}: cannot be imported: {type(exc).__name__}: {exc}") from None
    return module


def _import(name: str, where: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except Exception as exc:  # noqa: BLE001 -- a user's module: any failure is bad input, one line
        raise SchemeError(f"{where}: cannot be imported: {type(exc).__name__}: {exc}") from None


def _user_modules() -> Iterator[tuple[ModuleType, str]]:
    """(module, where) of every scheme from entry points and from :data:`ENV_VAR`."""
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        where = f"entry point '{ep.name} = {ep.value}' (group {ENTRY_POINT_GROUP})"
        yield _import(ep.value.split(":")[0], where), where
    for item in filter(None, os.environ.get(ENV_VAR, "").split(os.pathsep)):
        where = f"{ENV_VAR} entry '{item}'"
        if item.endswith(".py") or os.sep in item:
            yield _load_file(Path(item), where), where
        else:
            yield _import(item, where), where


def _check_presets(module: ModuleType, where: str) -> None:
    """A scheme outside this package names its preset folder (PRESETS), holding a <preset>.toml."""
    folder = option(module, "PRESETS")
    if folder is None:
        raise SchemeError(
            f"{where}: missing attribute 'PRESETS' "
            "(the folder of the scheme's <preset>.toml files; "
            "required for a scheme outside pt-codegen)"
        )
    if not Path(folder).is_dir() or not any(Path(folder).glob("*.toml")):
        raise SchemeError(
            f"{where}: attribute 'PRESETS' = '{folder}' must be a folder holding "
            "at least one <preset>.toml"
        )


class Registry(Mapping[str, ModuleType]):
    """Scheme name -> module, built on first use from :data:`BUILTIN`, entry points and
    :data:`ENV_VAR`."""

    def __init__(self) -> None:
        self._schemes: dict[str, ModuleType] | None = None

    def _add(
        self, schemes: dict[str, ModuleType], module: ModuleType, where: str, user: bool
    ) -> None:
        check_scheme(module, where)
        if module.NAME in schemes:
            raise SchemeError(
                f"{where}: attribute 'NAME' = {module.NAME!r} is already registered "
                f"(by {schemes[module.NAME].__name__})"
            )
        if user:
            _check_presets(module, where)
        schemes[module.NAME] = module

    def _load(self) -> dict[str, ModuleType]:
        if self._schemes is None:
            schemes: dict[str, ModuleType] = {}
            for module in BUILTIN:
                try:
                    self._add(
                        schemes, module, f"built-in scheme module {module.__name__}", user=False
                    )
                except SchemeError as exc:  # the package's own scheme: a bug, not bad input
                    raise RuntimeError(str(exc)) from None
            for module, where in _user_modules():
                self._add(schemes, module, where, user=True)
            self._schemes = schemes
        return self._schemes

    def reload(self) -> None:
        """Forget the schemes read so far (the next lookup reads entry points and the
        environment again)."""
        self._schemes = None

    def __getitem__(self, name: str) -> ModuleType:
        return self._load()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._load())

    def __len__(self) -> int:
        return len(self._load())


#: Every registered scheme by name.
SCHEMES = Registry()


def unknown_scheme(name: str) -> str:
    """The message for a scheme name that is not registered: the known ones, and how to add one."""
    return (
        f"unknown design {name!r}; known: {', '.join(sorted(SCHEMES))} "
        f"(a scheme of your own is registered with {ENV_VAR} or the entry point group "
        f"{ENTRY_POINT_GROUP}: docs/adding-a-scheme.md)"
    )


def get_scheme(name: str) -> ModuleType:
    """The registered scheme ``name`` (KeyError naming the known ones otherwise)."""
    try:
        return SCHEMES[name]
    except KeyError:
        raise KeyError(unknown_scheme(name)) from None
