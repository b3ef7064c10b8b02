"""Names: which identifiers the generated C and Python may use (C keywords, <math.h> names,
Python keywords).  The lowest layer: a design's prefix and every statement name are checked here."""
from __future__ import annotations

import keyword
import re

C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef
    union unsigned void volatile while _Bool _Complex _Imaginary""".split()
)
# Names a local must not take: <math.h> functions (a local of that name trips -Wshadow) and
# common macros.
_RESERVED = frozenset(
    """acos asin atan atan2 ceil cos cosh exp fabs floor fmod frexp ldexp log log10 modf pow sin
    sinh sqrt tan tanh fmin fmax isfinite isnan isinf round trunc j0 j1 jn y0 y1 yn gamma lgamma
    tgamma erf erfc expm1 log1p cbrt hypot copysign nan signbit NAN INFINITY st p in out""".split()
)
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def is_c_identifier(name: str) -> bool:
    """True when ``name`` is a valid C identifier that is no keyword and no <math.h> name."""
    return bool(_IDENT.match(name)) and name not in C_KEYWORDS and name not in _RESERVED and (
        not keyword.iskeyword(name)
    )
