"""The polynomial kernels of the elementary functions, fitted with mpmath.

Each kernel is a near-minimax polynomial (Chebyshev interpolation, ``mpmath.chebyfit``, at 60
digits) of a smooth function ``g`` on the reduced interval, its coefficients rounded once to
the target format.  The rounded coefficients are committed as exact hex in
:mod:`.coefficients` (so generation does not depend on mpmath's version);
``python -m pt_codegen.lowering.elementary.fit`` rewrites that file, and a test checks it is current.

* ``exp``:  exp(r)  = 1 + (r + r^2*g(r)),      g(r) = (e^r - 1 - r)/r^2,   |r| <= ln2/2 (+1 %)
* ``cos``:  cos(r)  = (1 - z/2) + z^2*g(z),    g(z) = (cos sqrt z - 1 + z/2)/z^2, z = r^2 <= (pi/4)^2 (+2 %)
* ``sin``:  sin(r)  = r + r*(z*g(z)),           g(z) = (sin sqrt z - sqrt z)/z^1.5
* ``tanh``: tanh(x) = x + x*(z*g(z)),           g(z) = (tanh sqrt z - sqrt z)/z^1.5, |x| <= TANH_SMALL
"""
from __future__ import annotations

import sys
from pathlib import Path

import mpmath as mp

from pt_codegen.lowering.elementary.formats import FORMATS

TANH_SMALL = 0.5625  # below it tanh is the odd polynomial; above, 1 - 2/(exp(2|x|) + 1)
#: Degree of g per kernel and format (the error bounds are in the fit's docstring table below).
DEGREES = {
    "single": {"exp": 4, "cos": 2, "sin": 3, "tanh": 5},
    "double": {"exp": 10, "cos": 5, "sin": 6, "tanh": 10},
}


def _g(name: str):
    def gexp(r):
        return mp.mpf(1) / 2 if r == 0 else (mp.exp(r) - 1 - r) / r ** 2

    def gcos(z):
        return mp.mpf(1) / 24 if z == 0 else (mp.cos(mp.sqrt(z)) - 1 + z / 2) / z ** 2

    def gsin(z):
        return -mp.mpf(1) / 6 if z == 0 else (mp.sin(mp.sqrt(z)) - mp.sqrt(z)) / (z * mp.sqrt(z))

    def gtanh(z):
        return -mp.mpf(1) / 3 if z == 0 else (mp.tanh(mp.sqrt(z)) - mp.sqrt(z)) / (z * mp.sqrt(z))

    return {"exp": gexp, "cos": gcos, "sin": gsin, "tanh": gtanh}[name]


def interval(name: str) -> tuple:
    a = mp.log(2) / 2 * mp.mpf("1.01")
    c = (mp.pi / 4 * mp.mpf("1.02")) ** 2
    return {"exp": (-a, a), "cos": (mp.mpf(0), c), "sin": (mp.mpf(0), c),
            "tanh": (mp.mpf(0), mp.mpf(TANH_SMALL) ** 2 * mp.mpf("1.01"))}[name]


def fit(name: str, precision: str) -> tuple[list[float], float]:
    """(coefficients highest degree first, rounded to the format; the fit's max error of g)."""
    fmt = FORMATS[precision]
    degree = DEGREES[precision][name]
    with mp.workdps(60):
        coeffs, err = mp.chebyfit(_g(name), list(interval(name)), degree + 1, error=True)
        return [fmt.round(float(c)) for c in coeffs], float(err)


def source() -> str:
    """The text of :mod:`.coefficients`."""
    lines = ['"""Kernel coefficients of the elementary functions, exact hex: written by',
             "``python -m pt_codegen.lowering.elementary.fit`` (mpmath.chebyfit at 60 digits, rounded once to the",
             'format); do not edit."""', "", "COEFFICIENTS = {"]
    for precision, kernels in DEGREES.items():
        lines.append(f"    {precision!r}: {{")
        for name in kernels:
            coeffs, err = fit(name, precision)
            hexes = ", ".join(repr(c.hex()) for c in coeffs)
            lines.append(f"        {name!r}: ({hexes}),  # max |g - fit| = {err:.3g}")
        lines.append("    },")
    lines.append("}")
    return "\n".join(lines) + "\n"


def main() -> int:
    path = Path(__file__).with_name("coefficients.py")
    path.write_text(source(), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
