"""The numeric precision of a design: one enum, one spelling per place it is written.

A design file and the CLI say ``single`` or ``double``; the C type is ``float`` or ``double``.
The limits below are those of IEEE-754 binary32 and binary64 (C's <float.h>), which the
feasibility checks and the oracles compare constants and values against."""
from __future__ import annotations

import enum

FLT_MAX = 3.4028234663852886e38
FLT_MIN = 1.1754943508222875e-38
DBL_MAX = 1.7976931348623157e308
DBL_MIN = 2.2250738585072014e-308


class Precision(str, enum.Enum):
    """``design.precision``: the value is the design file's spelling."""

    SINGLE = "single"
    DOUBLE = "double"

    @property
    def c_type(self) -> str:
        """The C (and manifest) name of the real type: ``float`` or ``double``."""
        return "float" if self is Precision.SINGLE else "double"

    @property
    def max(self) -> float:
        """The largest finite value of the type."""
        return FLT_MAX if self is Precision.SINGLE else DBL_MAX

    @property
    def min_normal(self) -> float:
        """The smallest positive normal value of the type."""
        return FLT_MIN if self is Precision.SINGLE else DBL_MIN


def c_type(precision: str) -> str:
    """``float`` or ``double`` for a design's ``precision`` (``single`` or ``double``)."""
    return Precision(precision).c_type
