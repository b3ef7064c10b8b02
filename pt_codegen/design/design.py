"""Designs: a scheme, its parameters, the sample time, the discretization and the limits.

A design is read from a preset (TOML shipped in ``pt_codegen/design/presets/<scheme>/<preset>.toml``)
and optionally overridden by a user's design file.  Every key is validated against its
:class:`~pt_codegen.core.spec.ParamSpec`; unknown keys, wrong types and out-of-range values are
refused with a message naming the file, the key and the allowed range.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

from pt_codegen.core.names import C_KEYWORDS
from pt_codegen.design.feasible import check_feasible
from pt_codegen.model.schemes import SCHEMES, get_scheme, unknown_scheme
from pt_codegen.model.schemes.protocol import CONTROLLERS, DELAYS, DISCRETIZATIONS, PRECISIONS
from pt_codegen.model.schemes.protocol import option as scheme_option
from pt_codegen.core.spec import DesignError, ParamSpec, any_real, positive, shown

#: The design choices (DISCRETIZATIONS, CONTROLLERS, DELAYS, PRECISIONS) are those of the scheme
#: contract (:mod:`pt_codegen.model.schemes.protocol`); each scheme declares the subset it
#: supports (``CONTROLLERS``: first = its default).
VELOCITY_SOURCES = ("measured", "estimated")
#: Inputs whose magnitude is checked every sample, by the ``limits`` key that bounds them.
#: A sample with a non-finite input, or one beyond its bound, is rejected (status BAD_INPUT).
INPUT_LIMITS = {"y": "y_abs_max", "xd": "y_abs_max", "v": "v_abs_max", "xd_dot": "v_abs_max",
                "xd_ddot": "a_abs_max"}
#: Defaults of the input bounds: far beyond anything the stage can do (travel ~100 um, so
#: |x| <= 1e3 um; |v| <= 1e7 um/s = 10 m/s; |a| <= 1e12 um/s^2), so they never trip in
#: operation and catch a broken sensor or reference generator.
INPUT_LIMIT_DEFAULTS = {"limits.y_abs_max": 1.0e3, "limits.v_abs_max": 1.0e7, "limits.a_abs_max": 1.0e12}
#: Largest finite float32 and smallest normal float32.  Every number of a design has a magnitude
#: within [spec.MAGNITUDE_MIN, spec.MAGNITUDE_MAX] = [1e-30, 1e30], inside this range, so no
#: constant of a single-precision design overflows to inf or flushes towards 0 (derived
#: constants are checked by feasible.py).
#: A description is printed into a C comment: one line of printable ASCII, no comment
#: delimiters, no backslash (line splices), at most this long.
DESCRIPTION_MAX = 200
#: The sample counter is a uint32_t: a horizon max(T1, T2) needs at most this many samples.
TICK_MAX = 2**32 - 1
#: Longest simulation, in samples of Ts: the sampled run records 7 doubles per sample (2e6
#: samples = 112 MB; 200 s at 10 kHz).
SIM_SAMPLES_MAX = 2_000_000

COMMON_SPECS: list[ParamSpec] = [
    ParamSpec("design", "Ts", lo=0.0, hi=1.0, unit="s", doc="sample time", runtime=False),
    ParamSpec("design", "discretization", kind="str", choices=DISCRETIZATIONS, runtime=False),
    ParamSpec("design", "velocity", kind="str", choices=VELOCITY_SOURCES, runtime=False,
              doc="measured: the input carries v; estimated: v = xh2"),
    ParamSpec("design", "precision", kind="str", choices=PRECISIONS, runtime=False, required=False),
    ParamSpec("design", "controller", kind="str", choices=CONTROLLERS, runtime=False, required=False,
              doc="sampling of the control law (default: the scheme's first CONTROLLERS entry)"),
    ParamSpec("design", "delay", kind="str", choices=DELAYS, runtime=False, required=False,
              doc="computation delay in samples, '0' or '1' (default '0')"),
    ParamSpec("design", "name", kind="str", runtime=False, required=False,
              doc="C prefix of every generated symbol (a C identifier)"),
    ParamSpec("design", "description", kind="str", runtime=False, required=False),
    positive("plant", "a0", "1/s^2", "k/m", runtime=False),
    positive("plant", "a1", "1/s", "b/m", runtime=False),
    positive("plant", "b0", "um/(V s^2)", "p/m", runtime=False),
    any_real("limits", "u_min", "V", "lowest command (amplifier input)", required=False),
    any_real("limits", "u_max", "V", "highest command (amplifier input)", required=False),
    positive("limits", "y_abs_max", "um", "largest accepted |y| and |xd| (else BAD_INPUT)", required=False),
    positive("limits", "v_abs_max", "um/s", "largest accepted |v| and |xd_dot| (else BAD_INPUT)", required=False),
    positive("limits", "a_abs_max", "um/s^2", "largest accepted |xd_ddot| (else BAD_INPUT)", required=False),
    positive("scenario", "t_end", "s", "simulated time", runtime=False),
    ParamSpec("scenario", "x0", kind="vector2", unit="um, um/s", doc="initial plant state", runtime=False),
    any_real("scenario", "xd_amplitude", "um", runtime=False),
    ParamSpec("scenario", "xd_frequency", lo=0.0, lo_open=False, unit="Hz", runtime=False),
    any_real("scenario", "xd_phase", "rad", runtime=False),
    any_real("scenario", "xd_offset", "um", runtime=False),
    any_real("scenario", "d_amplitude", "um/s^2", runtime=False),
    ParamSpec("scenario", "d_frequency", lo=0.0, lo_open=False, unit="Hz", runtime=False),
    any_real("scenario", "d_time_shift", "s", runtime=False),
]


def specs_for(scheme: str) -> dict[str, ParamSpec]:
    """All keys a design of ``scheme`` accepts, by ``section.key``."""
    specs = COMMON_SPECS + list(get_scheme(scheme).SPECS)
    return {s.path: s for s in specs}


def preset_folder(scheme: str) -> Traversable:
    """The folder of ``scheme``'s ``<preset>.toml`` files: its ``PRESETS``, else this package's
    ``presets/<scheme>``."""
    folder = scheme_option(get_scheme(scheme), "PRESETS")
    return resources.files("pt_codegen.design.presets").joinpath(scheme) if folder is None else Path(folder)


def preset_names(scheme: str) -> list[str]:
    """The presets of ``scheme``, sorted."""
    return sorted(p.name[:-5] for p in preset_folder(scheme).iterdir() if p.name.endswith(".toml"))


@dataclass(frozen=True)
class Design:
    """A validated design.  ``values`` maps ``section.key`` to a parsed, checked value."""

    scheme: str
    preset: str
    values: dict[str, Any]
    sources: tuple[str, ...]

    @property
    def name(self) -> str:
        """The C prefix: ``design.name``, else ``<scheme>_<preset>`` (``_f32`` for single precision)."""
        if self.values.get("design.name"):
            return self.values["design.name"]
        suffix = "_f32" if self.precision == "single" else ""
        return f"{self.scheme}_{self.preset.replace('-', '_')}{suffix}"

    @property
    def Ts(self) -> float:  # noqa: N802 (the paper's name)
        return self.values["design.Ts"]

    @property
    def discretization(self) -> str:
        return self.values["design.discretization"]

    @property
    def velocity(self) -> str:
        return self.values["design.velocity"]

    @property
    def precision(self) -> str:
        return self.values.get("design.precision", "double")

    @property
    def controller(self) -> str:
        """``explicit`` or ``implicit``: the design's value, else the scheme's default."""
        return self.values.get("design.controller", get_scheme(self.scheme).CONTROLLERS[0])

    @property
    def delay(self) -> int:
        """Computation delay in samples (0 or 1)."""
        return int(self.values.get("design.delay", "0"))

    @property
    def limits(self) -> tuple[float, float] | None:
        if "limits.u_min" in self.values:
            return self.values["limits.u_min"], self.values["limits.u_max"]
        return None

    def get(self, path: str) -> Any:
        return self.values[path]

    def param(self, key: str) -> float:
        """A scheme or plant parameter by bare key (``k1``, ``a0``...)."""
        for section in ("plant", "observer", "controller", "limits"):
            if f"{section}.{key}" in self.values:
                return self.values[f"{section}.{key}"]
        raise KeyError(key)

    def with_values(self, source: str = "<override>", **overrides: Any) -> "Design":
        """A copy with ``section__key=value`` overrides, validated again; ``source`` names
        where they come from in messages (e.g. ``option --t-end``)."""
        raw = _nest(self.values)
        for k, v in overrides.items():
            section, key = k.split("__", 1)
            raw.setdefault(section, {})[key] = v
        return _validate(self.scheme, self.preset, raw, self.sources + (source,))


def _nest(flat: dict[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for path, v in flat.items():
        section, key = path.split(".", 1)
        out.setdefault(section, {})[key] = list(v) if isinstance(v, tuple) else v
    return out


def _read_toml(text: str, where: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(f"{where}: not valid TOML: {shown(exc)}") from None


def _merge(base: dict, over: dict, specs: dict[str, ParamSpec], where: str) -> dict:
    sections = {p.split(".")[0] for p in specs}
    out = {k: dict(v) for k, v in base.items()}
    for section, table in over.items():
        if section not in sections:
            raise DesignError(f"{where}: unknown section [{shown(section)}]; allowed: {', '.join(sorted(sections))}")
        if not isinstance(table, dict):
            raise DesignError(f"{where}: '{section}' must be a table [{section}]")
        for key, value in table.items():
            if f"{section}.{key}" not in specs:
                allowed = sorted(p.split(".", 1)[1] for p in specs if p.startswith(section + "."))
                raise DesignError(f"{where}: unknown key '{section}.{shown(key)}'; allowed in [{section}]: {', '.join(allowed)}")
            out.setdefault(section, {})[key] = value
    return out


def check_description(text: str) -> str | None:
    """Why ``text`` cannot be printed into a C comment, or None when it can."""
    if len(text) > DESCRIPTION_MAX:
        return f"is longer than {DESCRIPTION_MAX} characters"
    bad = sorted({c for c in text if not (" " <= c <= "~")})
    if bad:
        return "may hold printable ASCII only (no newline, tab or other control or non-ASCII character); got " + ", ".join(repr(c) for c in bad)
    for seq in ("*/", "/*", "\\"):
        if seq in text:
            return f"must not contain {seq!r} (it would end or nest the C comment it is printed in)"
    return None


_PREFIX = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_prefix(name: str) -> str | None:
    """Why ``name`` cannot prefix every generated C symbol, or None when it can.

    The prefix never appears alone in the generated code (every symbol is ``<name>_...``, the
    files ``<name>.h``...), so a name that equals a local or a <math.h> function (``p``, ``st``,
    ``in``, ``sin``) is fine; a C keyword is refused only to keep the API readable.  Upper-case
    letters are refused: the include guard and the status macros are the upper-case name, so
    ``Ctrl`` and ``ctrl`` would share them."""
    if not isinstance(name, str) or not _PREFIX.fullmatch(name):
        return "is not a C identifier (ASCII letters, digits and '_', not starting with a digit)"
    if name != name.lower():
        return ("must be lower case: its upper-case form names the include guard and the status macros "
                f"({name.upper()}_H, {name.upper()}_OK), which names differing only in case would share")
    if name.startswith("_"):
        return "must not start with '_' (identifiers starting with '_' are reserved in C)"
    if name in C_KEYWORDS:
        return "is a C keyword"
    if len(name) > 48:
        return "is longer than 48 characters"
    return None


def _validate(scheme: str, preset: str, raw: dict, sources: tuple[str, ...],
              origins: dict[str, str] | None = None) -> Design:
    """Check ``raw`` (section -> key -> value); messages name ``sources[-1]``, or for a key
    set elsewhere (a command-line option) its ``origins`` entry."""
    where = sources[-1]
    origins = origins or {}
    if scheme not in SCHEMES:
        raise DesignError(f"{where}: {unknown_scheme(scheme)}")
    specs = specs_for(scheme)
    if preset not in preset_names(scheme):
        raise DesignError(f"{where}: unknown preset {preset!r} of design {scheme!r}")
    values: dict[str, Any] = {}
    for path, spec in specs.items():
        section, key = path.split(".", 1)
        if key in raw.get(section, {}):
            values[path] = spec.check(raw[section][key], origins.get(path, where))
        elif spec.required and spec.section != "limits":
            raise DesignError(f"{where}: missing key '{path}' ({spec.range_text()})")
    if ("limits.u_min" in values) != ("limits.u_max" in values):
        raise DesignError(f"{where}: key 'limits.u_min' and 'limits.u_max' must be given together")
    if "limits.u_min" in values and not values["limits.u_min"] < values["limits.u_max"]:
        raise DesignError(f"{where}: key 'limits.u_min' = {values['limits.u_min']!r} must be below limits.u_max = {values['limits.u_max']!r}")
    for path, default in INPUT_LIMIT_DEFAULTS.items():
        values.setdefault(path, default)
    name = values.get("design.name")
    if name is not None and (why := check_prefix(name)):
        raise DesignError(f"{where}: key 'design.name' = {shown(repr(name))} {why}")
    text = values.get("design.description")
    if text is not None and (why := check_description(text)):
        raise DesignError(f"{where}: key 'design.description' {why}")
    sch = get_scheme(scheme)
    for key, allowed in (("discretization", sch.DISCRETIZATIONS), ("controller", sch.CONTROLLERS),
                         ("delay", sch.DELAYS), ("precision", scheme_option(sch, "PRECISIONS"))):
        path = f"design.{key}"
        if path in values and values[path] not in allowed:
            raise DesignError(f"{origins.get(path, where)}: key '{path}' = {values[path]!r} is not supported by "
                              f"design {scheme!r}; allowed: {', '.join(repr(a) for a in allowed)}")
    for key, message in get_scheme(scheme).cross_checks(values):
        raise DesignError(f"{where}: key '{key}' {message}")
    _check_times(values, where)
    design = Design(scheme, preset, values, sources)
    if why := check_prefix(design.name):
        raise DesignError(f"{where}: the design's C prefix {design.name!r} {why}; set design.name")
    check_feasible(design, where)
    return design


def _check_times(values: dict[str, Any], where: str) -> None:
    """Ts against the prescribed times and the sample counter, and the simulated time."""
    ts = values["design.Ts"]
    t_end = values["scenario.t_end"]
    if not ts <= t_end <= SIM_SAMPLES_MAX * ts:
        raise DesignError(f"{where}: key 'scenario.t_end' = {t_end!r} must be from one sample to {SIM_SAMPLES_MAX} samples: "
                          f"[{ts!r}, {SIM_SAMPLES_MAX * ts!r}] s at design.Ts = {ts!r}")
    for i, bound in ((0, "limits.y_abs_max"), (1, "limits.v_abs_max")):
        x = values["scenario.x0"][i]
        if not abs(x) <= values[bound]:
            raise DesignError(f"{where}: key 'scenario.x0' = {list(values['scenario.x0'])!r}: x0[{i}] = {x!r} is beyond the "
                              f"input bound {bound} = {values[bound]!r} (every sample would be rejected); "
                              f"allowed [{-values[bound]!r}, {values[bound]!r}]")
    for path in ("observer.T1", "controller.T2"):
        if path not in values:
            continue
        if values[path] < ts:
            raise DesignError(f"{where}: key '{path}' = {values[path]!r} is shorter than one sample: allowed "
                              f"[{ts!r}, {TICK_MAX * ts!r}] s at design.Ts = {ts!r} (a prescribed time must be at least Ts)")
        if values[path] / ts > TICK_MAX:
            raise DesignError(f"{where}: key '{path}' = {values[path]!r} is beyond the uint32 sample counter: "
                              f"{values[path] / ts:.4g} samples > {TICK_MAX}; allowed [{ts!r}, {TICK_MAX * ts!r}] s at design.Ts = {ts!r}")


def load_design(scheme: str, preset: str = "sim-a", design_file: str | Path | None = None,
                options: dict[str, tuple[str, Any]] | None = None) -> Design:
    """Read ``preset`` of ``scheme``, apply ``design_file`` and then ``options`` (``section.key``
    -> (option name, value), e.g. ``{"design.discretization": ("--discretization", "rk4")}``)
    over it, and validate the result once."""
    if scheme not in SCHEMES:
        raise DesignError(unknown_scheme(scheme))
    names = preset_names(scheme)
    if preset not in names:
        raise DesignError(f"design {scheme!r}: unknown preset {preset!r}; known: {', '.join(names)}")
    specs = specs_for(scheme)
    res = preset_folder(scheme).joinpath(f"{preset}.toml")
    where = f"preset {scheme}/{preset}.toml"
    raw = _merge({}, _read_toml(res.read_text(encoding="utf-8"), where), specs, where)
    sources: tuple[str, ...] = (where,)
    if design_file is not None:
        path = Path(design_file)
        where = f"design file '{shown(path, None)}'"
        try:
            text = path.read_bytes().decode("utf-8")
        except OSError as exc:
            raise DesignError(f"{where}: cannot be read: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise DesignError(f"{where}: is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
                              "a design file is TOML, which is UTF-8") from None
        raw = _merge(raw, _read_toml(text, where), specs, where)
        sources += (where,)
    origins = {}
    for path, (option, value) in (options or {}).items():
        section, key = path.split(".", 1)
        raw.setdefault(section, {})[key] = value
        origins[path] = f"option {option}"
    return _validate(scheme, preset, raw, sources, origins)


def changed_values(design: Design) -> dict[str, Any]:
    """The keys whose values differ from the design's preset (what a design file changed)."""
    base = load_design(design.scheme, design.preset).values
    return {k: v for k, v in sorted(design.values.items()) if base.get(k) != v}


def design_from_values(scheme: str, preset: str, values: dict[str, Any], where: str) -> Design:
    """Rebuild and re-validate a design from flat ``section.key`` values (e.g. a manifest's)."""
    return _validate(scheme, preset, _nest(values), (where,))
