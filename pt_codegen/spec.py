"""Parameter specifications: type, allowed range, unit and role of every design key.

A :class:`ParamSpec` says where a key lives (``section.key``), what it may hold, and whether it
becomes a run-time member of the generated ``params`` struct or is folded in at generation time.
Validation errors name the file, the key and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


class DesignError(ValueError):
    """A design file or preset that cannot be accepted; the message says where and why."""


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
        return f"{what}{left}{lo}, {hi}{right}"

    def _check_number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DesignError(
                f"{where}: key '{self.path}' must be {self.range_text()}, got {type(value).__name__} {value!r}"
            )
        x = float(value)
        bad = not math.isfinite(x)
        if self.lo is not None:
            bad |= x <= self.lo if self.lo_open else x < self.lo
        if self.hi is not None:
            bad |= x >= self.hi if self.hi_open else x > self.hi
        if bad:
            raise DesignError(f"{where}: key '{self.path}' = {value!r} is outside the allowed range: {self.range_text()}")
        return x

    def check(self, value: Any, where: str) -> Any:
        """Return the validated, normalised value or raise :class:`DesignError`."""
        if self.kind == "float":
            return self._check_number(value, where)
        if self.kind == "vector2":
            if not isinstance(value, list) or len(value) != 2:
                raise DesignError(f"{where}: key '{self.path}' must be a list of {self.range_text()}, got {value!r}")
            return tuple(self._check_number(v, where) for v in value)
        if self.kind == "str":
            if self.choices and isinstance(value, int) and not isinstance(value, bool) and str(value) in self.choices:
                value = str(value)  # a numeric choice (design.delay = 1) may be written as a TOML integer
            if not isinstance(value, str):
                raise DesignError(f"{where}: key '{self.path}' must be {self.range_text()}, got {value!r}")
            if self.choices and value not in self.choices:
                raise DesignError(f"{where}: key '{self.path}' = {value!r} is not allowed: {self.range_text()}")
            return value
        raise AssertionError(self.kind)


def positive(section: str, key: str, unit: str = "", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, lo=0.0, unit=unit, doc=doc, **kw)


def unit_interval(section: str, key: str, unit: str = "s", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, lo=0.0, hi=1.0, unit=unit, doc=doc, **kw)


def any_real(section: str, key: str, unit: str = "", doc: str = "", **kw: Any) -> ParamSpec:
    return ParamSpec(section, key, unit=unit, doc=doc, **kw)
