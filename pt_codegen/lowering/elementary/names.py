"""The names of the generated elementary functions (no other import: the printers use it)."""
from __future__ import annotations

#: The functions :mod:`.functions` defines.
NAMES = ("exp", "expm1", "cos", "sin", "tanh")
GENERATED = frozenset(NAMES)

