"""Registry of control schemes (observer + controller pairs) the toolchain can generate.

A scheme is a module with the interface the generic code (:mod:`..discretize`,
:mod:`..simulate`, :mod:`..emit`, :mod:`..design`) uses:

* ``NAME``, ``TITLE``, ``SPECS`` (list of :class:`~pt_codegen.core.spec.ParamSpec`), ``symbols()``,
  ``cross_checks(values)``;
* ``STATE`` (the three observer states), ``STATE_UNITS``, ``STATE_INIT`` (state -> param key);
* ``DISCRETIZATIONS``: the observer discretizations it supports (``zoh`` needs an observer
  linear in xh and ``observer_polynomial(P)``);
* ``observer_gain(lb, P, t, tag)``: lets the time-varying observer gains at time ``t`` and
  returns them as one opaque value (or None), which the generic code only passes on to
  ``observer_rhs(P, xh, y, v, u, gain)``;
* ``controller(lb, P, t, y, x2, dhat, xd, xd_dot, xd_ddot)``: lets the controller statements
  (among them ``e1`` and ``s``) and returns ``u_raw``;
* ``OUTPUTS``: outputs after the common ones (u, u_raw, xhat1, xhat2, dhat), as (field, name of
  the statement shown);
* ``horizon(P)``: time from which no gain varies (the sample counter stops there), or None when
  no gain depends on time (the step then has no sample counter);
* ``metric_times(design)``: (t_obs, t_ctrl), window starts of max |d - d_hat| and max |e1|;
* ``SOURCE_NOTE`` (lines of the C file's opening comment), ``HORIZON_COMMENT`` (comment above the
  counter advance), ``header_notes(design)`` (extra lines for the generated header).
"""
from __future__ import annotations

from types import ModuleType

from pt_codegen.model.schemes import fteso_csmc
from pt_codegen.model.schemes import pteso_ptsmc
from pt_codegen.model.schemes import spteso_ptnsmc

SCHEMES: dict[str, ModuleType] = {m.NAME: m for m in (pteso_ptsmc, spteso_ptnsmc, fteso_csmc)}


def get_scheme(name: str) -> ModuleType:
    try:
        return SCHEMES[name]
    except KeyError:
        raise KeyError(f"unknown design {name!r}; known: {', '.join(sorted(SCHEMES))}") from None
