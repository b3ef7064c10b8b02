"""The tuned comparison's designs (issue 21, item 2): every scheme's gains from a design file.

``reproduce --tuned DIR`` runs the experiment a second time with each scheme's gains read from
``DIR/<scheme>_<preset>.toml`` (the TOML of ``generate --design-file``, over the same preset;
``pt-codegen tune`` writes them).  The law stays the one fixed before the runs (:mod:`.laws`)
unless the file's ``[design]`` section names its own.  Every file is read and validated before
any run, so a missing or bad one is one line and exit 2, never a half-made report.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from pt_codegen.core.spec import DesignError, shown
from pt_codegen.design.design import Design, load_design


def tuned_path(tuned_dir: str | Path, scheme: str, preset: str) -> Path:
    """Where the tuned design file of (scheme, preset) is."""
    return Path(tuned_dir) / f"{scheme}_{preset}.toml"


def load_tuned(tuned_dir: str | Path, scheme: str, preset: str, law: dict | None = None) -> Design:
    """The tuned design of (scheme, preset): the preset, the file, then the fixed ``law``'s keys
    (``with_values`` keywords) that the file's [design] section does not set; named ``_tuned``."""
    path = tuned_path(tuned_dir, scheme, preset)
    if not path.is_file():
        raise DesignError(f"--tuned {shown(tuned_dir, None)}: no design file {path.name} for scheme {scheme!r} "
                          f"(the tuned comparison needs one per scheme: <scheme>_{preset}.toml)")
    d = load_design(scheme, preset, path)
    own = tomllib.loads(path.read_text(encoding="utf-8")).get("design", {})
    over = {k: v for k, v in (law or {}).items() if k.split("__", 1)[1] not in own}
    return d.with_values(design__name=f"{d.name}_tuned", **over)


def check(tuned_dir: str | Path, schemes: tuple[str, ...], preset: str) -> None:
    """Refuse (DesignError, one line) a folder that is missing, or a file that is missing or bad."""
    if not Path(tuned_dir).is_dir():
        raise DesignError(f"--tuned {shown(tuned_dir, None)}: not a folder (it must hold <scheme>_{preset}.toml per scheme)")
    for scheme in schemes:
        load_tuned(tuned_dir, scheme, preset)
