"""Parameter specifications: type, allowed range, unit and role of every design key.

A :class:`ParamSpec` says where a key lives (``section.key``), what it may hold, and whether it
becomes a run-time member of the generated ``params`` struct or is folded in at generation time.
Validation errors name the file, the key and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: Largest and smallest magnitude of any number a design may hold (0 aside, where its range
#: allows 0).  The units are um, V and s, so 1e30 is beyond any stage by twenty decades; and
#: products of up to ten such numbers (rho^3*l3, (rho0*Gamma1)^4 ... in the step and in the gain
#: conditions) stay finite in double (1e300 < 1.8e308).
MAGNITUDE_MAX = 1e30
MAGNITUDE_MIN = 1e-30


class DesignError(ValueError):
    """A design file or preset that cannot be accepted; the message says where and why."""


def shown(text: object, limit: int | None = 120) -> str:
    """``text`` fit for a one-line message: control, escape and other non-printable characters
    (ANSI sequences, newlines, bidi overrides) are written as Python escapes, so a key or value
    from a design file cannot forge or recolour the terminal's output; cut after ``limit``
    characters (None: never, for paths and commands)."""
    s = str(text)
    if not s.isprintable():
        s = "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)
    return s if limit is None or len(s) <= limit else s[:limit] + "..."


@dataclass(frozen=True)
class ParamSpec:
    section: str
    key: str
    kind: str = "float"  # float | str | vector2
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = True
    choices: tuple[str, ...] = ()
    unit: str = ""
    doc: str = ""
    runtime: bool = True  # a member of the generated params struct
    required: bool = True

    @property
    def path(self) -> str:
        return f"{self.section}.{self.key}"

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "str":
            return "a string"
        lo = "-inf" if self.lo is None else repr(self.lo)
        hi = "+inf" if self.hi is None else repr(self.hi)
        left = "(" if (self.lo is None or self.lo_open) else "["
        right = ")" if (self.hi is None or self.hi_open) else "]"
        what = "two finite numbers each in " if self.kind == "vector2" else "a finite number in "
        zero = " or 0" if self.allows(0.0) else ""
        return f"{what}{left}{lo}, {hi}{right} with |x| in [{MAGNITUDE_MIN!r}, {MAGNITUDE_MAX!r}]{zero}"

    def allows(self, x: float) -> bool:
        """True when ``x`` is inside this key's range: finite, within lo/hi and, unless 0, of a
        magnitude within [MAGNITUDE_MIN, MAGNITUDE_MAX]."""
        if not math.isfinite(x):
            return False
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi):
            return False
        return x == 0.0 or MAGNITUDE_MIN <= abs(x) <= MAGNITUDE_MAX

    def bounds(self) -> tuple[float, float, bool, bool]:
        """(lowest, highest, lowest included, highest included) allowed value: lo/hi clipped to
        +-MAGNITUDE_MAX (what a run-time check of the key compares against)."""
        lo, lo_in = (-MAGNITUDE_MAX, True) if self.lo is None else (self.lo, not self.lo_open)
        hi, hi_in = (MAGNITUDE_MAX, True) if self.hi is None else (self.hi, not self.hi_open)
        if lo < -MAGNITUDE_MAX:
            lo, lo_in = -MAGNITUDE_MAX, True
        if hi > MAGNITUDE_MAX:
            hi, hi_in = MAGNITUDE_MAX, True
        return lo, hi, lo_in, hi_in

    def _check_number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DesignError(
                f"{where}: key '{self.path}' must be {self.range_text()}, got {type(value).__name__} {shown(repr(value))}"
            )
        try:
            x = float(value)
        except OverflowError:  # a TOML integer beyond double
            x = math.inf
        if not self.allows(x):
            raise DesignError(f"{where}: key '{self.path}' = {shown(repr(value))} is outside the allowed range: {self.range_text()}")
        return x

    def check(self, value: Any, where: str) -> Any:
        """Return the validated, normalised value or raise :class:`DesignError`."""
        if self.kind == "float":
            return self._check_number(value, where)
        if self.kind == "vector2":
            if not isinstance(value, list) or len(value) != 2:
                raise DesignError(f"{where}: key '{self.path}' must be a list of {self.range_text()}, got {shown(repr(value))}")
            return tuple(self._check_number(v, where) for v in value)
        if self.kind == "str":
            if self.choices and isinstance(value, int) and not isinstance(value, bool) and str(value) in self.choices:
                value = str(value)  # a numeric choice (design.delay = 1) may be written as a TOML integer
            if not isinstance(value, str):
                raise DesignError(f"{where}: key '{self.path}' must be {self.range_text()}, got {shown(repr(value))}")
            if self.choices and value not in self.choices:
                raise DesignError(f"{where}: key '{self.path}' = {shown(repr(value))} is not allowed: {self.range_text()}")
            return value
        raise AssertionError(self.kind)


def positive(section: str, key: str, unit: str = "", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, lo=0.0, unit=unit, doc=doc, **kw)


def unit_interval(section: str, key: str, unit: str = "s", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, lo=0.0, hi=1.0, unit=unit, doc=doc, **kw)


def any_real(section: str, key: str, unit: str = "", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, unit=unit, doc=doc, **kw)
