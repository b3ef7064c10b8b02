"""The scheme contract: what a scheme module must define, what it may define, and the check.

A scheme (an observer + controller pair) is a Python module.  :class:`Scheme` states every
attribute the generic code reads (the design loader, the lowering, the simulators, the code
generator); :data:`OPTIONAL` names every hook it may leave out, with what the generic code does
then, and :data:`DEFAULTS` the values of the optional data attributes.  The generic code asks
for an optional hook with :func:`has_hook` and for optional data with :func:`option`, never with
``hasattr``: a name that is not declared here is an error, so the contract and the probes
cannot drift apart.  :func:`check_scheme` checks a module against the contract when it is
registered (:mod:`pt_codegen.model.schemes`); a missing or malformed piece is one
:class:`SchemeError` line naming the attribute.

The design choices every scheme picks from (:data:`DISCRETIZATIONS`, :data:`CONTROLLERS`,
:data:`DELAYS`, :data:`PRECISIONS`) are defined here once: the design loader offers them, the
lowering keys its methods by them and a scheme declares the subset it supports.
docs/adding-a-scheme.md describes the contract for a contributor.
"""

from __future__ import annotations

import inspect
from types import ModuleType, SimpleNamespace
from typing import Any, Protocol

import sympy as sp

from pt_codegen.core.precision import Precision
from pt_codegen.core.spec import DesignError, ParamSpec
from pt_codegen.ir.statements import Field, LetBuilder

#: Observer discretizations over one sample (``design.discretization``); the lowering has one
#: method per name (:data:`pt_codegen.lowering.discretizations.METHODS`).
DISCRETIZATIONS = ("euler", "rk4", "zoh")
#: How the control law is sampled: ``explicit`` evaluates the law at t_k and holds it;
#: ``implicit`` is the sampled-data law (a scheme's ``sampled_controller``, or its
#: ``controller(..., implicit=model)`` projection law).
CONTROLLERS = ("explicit", "implicit")
#: Computation delay in samples: 0 applies u_k at t_k; 1 applies it at t_k+1.
DELAYS = ("0", "1")
#: Real type of the generated step, the default first (the design-file spelling of
#: :class:`~pt_codegen.core.precision.Precision`).
PRECISIONS = (Precision.DOUBLE.value, Precision.SINGLE.value)


class SchemeError(DesignError):
    """A scheme module that does not meet the contract (bad input when it is a user's module)."""


class Scheme(Protocol):
    """Every attribute a scheme module must define (the optional ones are in :data:`OPTIONAL`)."""

    NAME: str  #: the registry key and the design's ``scheme`` (a C identifier, lower case)
    TITLE: str  #: one line for the generated header
    SPECS: list[ParamSpec]  #: the scheme's keys (sections observer, controller)
    STATE: tuple[str, ...]  #: the observer state names (three: x1, x2, d estimates)
    STATE_UNITS: dict[str, str]  #: state name -> unit
    STATE_INIT: dict[str, str]  #: state name -> param key of its start value
    DISCRETIZATIONS: tuple[
        str, ...
    ]  #: subset of :data:`DISCRETIZATIONS` (zoh: observer linear in xh)
    CONTROLLERS: tuple[str, ...]  #: subset of :data:`CONTROLLERS`; the first is the default
    DELAYS: tuple[str, ...]  #: subset of :data:`DELAYS`
    OBSERVER: str  #: short observer name for comments of the generated code
    OUTPUTS: list[tuple[Field, str]]  #: outputs after the common ones: (field, statement shown)
    SOURCE_NOTE: list[str]  #: lines of the C file's opening comment (where the equations come from)
    HORIZON_COMMENT: str  #: comment above the sample counter's advance

    def symbols(self) -> SimpleNamespace:
        """One real SymPy symbol per observer/controller key, plus the plant's a0, a1, b0."""

    def cross_checks(self, values: dict[str, Any]) -> list[tuple[str, str]]:
        """(key, message) for each relation between keys that ``values`` breaks."""

    def observer_gain(self, lb: LetBuilder, P: SimpleNamespace, t: sp.Expr, tag: str = "") -> Any:
        """Let the observer's gains at ``t``; one opaque value (or None) for ``observer_rhs``."""

    def observer_rhs(
        self, P: SimpleNamespace, xh: list, y: Any, v: Any, u: Any, gain: Any
    ) -> list[sp.Expr]:
        """The observer's right-hand side (three expressions)."""

    def controller(
        self,
        lb: LetBuilder,
        P: SimpleNamespace,
        t: Any,
        y: Any,
        x2: Any,
        dhat: Any,
        xd: Any,
        xd_dot: Any,
        xd_ddot: Any,
    ) -> Any:
        """Let the controller statements (``e1`` among them) and return ``u_raw``."""

    def horizon(self, P: SimpleNamespace) -> sp.Expr | None:
        """Time from which no gain varies (the sample counter stops there), or None."""

    def metric_times(self, design: Any) -> tuple[float, float]:
        """(t_obs, t_ctrl): window starts of max |d - d_hat| and max |e1|."""

    def header_notes(self, design: Any) -> list[str]:
        """Extra lines for the generated header."""


#: Optional hooks (functions) and what the generic code does when a scheme leaves one out.
OPTIONAL: dict[str, str] = {
    "observer_polynomial": "P -> [1, a, b, c], the observer's characteristic polynomial; 'zoh' "
    "places its poles from it (without: no Hurwitz check, the implicit law's model takes any "
    "Hurwitz pattern)",
    "zoh_gain_scale": "gain -> what scales the polynomial's roots in 'zoh' (default: the gain)",
    "zoh_update": "(lb, P, gain, xh, y, u, z) -> the next state of a nonlinear 'zoh' phase "
    "(default: the linear update)",
    "sampled_controller": "(lb, P, setup, y, x2, dhat, xd, xd_dot, xd_ddot) -> Law: the "
    "predictive implicit law (without: 'implicit' calls controller(..., implicit=model))",
    "surface_functions": "(P, t) -> (Gamma2, e1, z1, z2, s) of t: read by sampled_controller",
    "sliding_surface": "(P, z1, z2, G2) -> s: the PTSMC surface (25), through which the condition "
    "rows read runs (without: the baselines' rows)",
    "control_law": "the law as printed, an expression (the closed loop (28) substitutes it)",
    "PRECISIONS": "the subset of PRECISIONS the scheme supports (default: both)",
    "ZOH_NOTE": "the header note of a 'zoh' design (default: the PTESO's)",
    "CONDITIONS": "dotted name of a module with conditions(design, observations, full), the "
    "scheme's gain conditions (default None: none)",
    "PRESETS": "the folder of the scheme's <preset>.toml files (default: "
    "pt_codegen/design/presets/<NAME>; required outside pt-codegen)",
}

#: Values of the optional data attributes a scheme leaves out.
DEFAULTS: dict[str, Any] = {
    "PRECISIONS": PRECISIONS,
    "ZOH_NOTE": "The zoh observer's pole pattern (l1, l2, l3) and the plant model are folded in; "
    "rho0, mu1 and T1 stay tunable.",
    "CONDITIONS": None,
    "PRESETS": None,
}

#: What an optional hook needs besides itself.
_NEEDS: dict[str, tuple[str, ...]] = {
    "sampled_controller": ("surface_functions", "control_law"),
    "zoh_update": ("observer_polynomial",),
}


def _required_functions() -> tuple[str, ...]:
    """The functions :class:`Scheme` requires, in the order it states them."""
    return tuple(
        n for n, v in vars(Scheme).items() if inspect.isfunction(v) and not n.startswith("_")
    )


def required_members() -> tuple[str, ...]:
    """The names :class:`Scheme` requires: its annotated attributes, then its functions."""
    return tuple(Scheme.__annotations__) + _required_functions()


def has_hook(scheme: ModuleType, name: str) -> bool:
    """Whether ``scheme`` defines the optional hook ``name`` (declared in :data:`OPTIONAL`)."""
    if name not in OPTIONAL:
        raise KeyError(
            f"{name!r} is not an optional hook of the scheme contract; "
            f"declared: {', '.join(OPTIONAL)}"
        )
    return hasattr(scheme, name)


def option(scheme: ModuleType, name: str) -> Any:
    """The optional data attribute ``name`` of ``scheme``, else its default (:data:`DEFAULTS`)."""
    if name not in DEFAULTS:
        raise KeyError(
            f"{name!r} is not an optional attribute of the scheme contract; "
            f"declared: {', '.join(DEFAULTS)}"
        )
    return getattr(scheme, name, DEFAULTS[name])


def check_scheme(module: ModuleType, where: str) -> None:
    """Raise :class:`SchemeError` (one line: ``where``, the attribute, what it must be) unless
    ``module`` meets the contract."""
    for name in required_members():
        if not hasattr(module, name):
            raise SchemeError(
                f"{where}: missing required attribute '{name}' of the scheme contract "
                "(see docs/adding-a-scheme.md)"
            )
    for name in _required_functions():
        if not callable(getattr(module, name)):
            raise SchemeError(f"{where}: attribute '{name}' must be a function")
    for name, need in _NEEDS.items():
        for other in need:
            if hasattr(module, name) and not hasattr(module, other):
                raise SchemeError(
                    f"{where}: attribute '{name}' needs '{other}' too (see docs/adding-a-scheme.md)"
                )
    _check_data(module, where)


def _subset(
    module: ModuleType, name: str, allowed: tuple[str, ...], where: str, value: Any = None
) -> None:
    value = getattr(module, name) if value is None else value
    if not isinstance(value, tuple) or not value or not set(value) <= set(allowed):
        raise SchemeError(
            f"{where}: attribute '{name}' = {value!r} must be a non-empty tuple of "
            f"{', '.join(repr(a) for a in allowed)}"
        )


def _check_data(module: ModuleType, where: str) -> None:
    """The data attributes: types, the choices, the state's units and start keys."""
    name = module.NAME
    if not isinstance(name, str) or not name.isidentifier() or name != name.lower():
        raise SchemeError(f"{where}: attribute 'NAME' = {name!r} must be a lower-case identifier")
    for attr, allowed in (
        ("DISCRETIZATIONS", DISCRETIZATIONS),
        ("CONTROLLERS", CONTROLLERS),
        ("DELAYS", DELAYS),
    ):
        _subset(module, attr, allowed, where)
    _subset(module, "PRECISIONS", PRECISIONS, where, option(module, "PRECISIONS"))
    if (
        "implicit" in module.CONTROLLERS
        and not has_hook(module, "sampled_controller")
        and "implicit" not in inspect.signature(module.controller).parameters
    ):
        raise SchemeError(
            f"{where}: attribute 'CONTROLLERS' offers 'implicit' but neither "
            "'sampled_controller' nor controller(..., implicit=None) is defined"
        )
    if "zoh" in module.DISCRETIZATIONS and not has_hook(module, "observer_polynomial"):
        raise SchemeError(
            f"{where}: attribute 'DISCRETIZATIONS' offers 'zoh' but 'observer_polynomial' "
            "(the pole pattern zoh places) is not defined"
        )
    if not isinstance(module.STATE, tuple) or len(module.STATE) != 3:
        raise SchemeError(
            f"{where}: attribute 'STATE' = {module.STATE!r} must be a tuple of three state names"
        )
    for attr in ("STATE_UNITS", "STATE_INIT"):
        missing = [s for s in module.STATE if s not in getattr(module, attr)]
        if missing:
            raise SchemeError(f"{where}: attribute '{attr}' has no entry for state {missing[0]!r}")
    if not all(isinstance(s, ParamSpec) for s in module.SPECS):
        raise SchemeError(f"{where}: attribute 'SPECS' must be a list of ParamSpec")
    keys = {s.key for s in module.SPECS}
    for state, key in module.STATE_INIT.items():
        if key not in keys:
            raise SchemeError(
                f"{where}: attribute 'STATE_INIT' maps {state!r} to {key!r}, "
                "which is not a key of SPECS"
            )
    conditions = option(module, "CONDITIONS")
    if conditions is not None and not isinstance(conditions, str):
        raise SchemeError(
            f"{where}: attribute 'CONDITIONS' must be a dotted module name (a str) or None"
        )
