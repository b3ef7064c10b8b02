"""The names of the generated elementary functions (no other import: the printers use it)."""
from __future__ import annotations

#: The functions :mod:`.functions` defines.
NAMES = ("exp", "cos", "sin", "tanh")
GENERATED = frozenset(NAMES)


def c_name(name: str, single: bool) -> str:
    """The name the generated C and Python call: ``ptc_expf`` (single), ``ptc_exp`` (double)."""
    return f"ptc_{name}{'f' if single else ''}"
