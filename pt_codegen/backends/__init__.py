"""Backends: each prints the lowered op list (:mod:`pt_codegen.lowering`) in its own language,
with its own printer, configuration and templates (``c/``, ``python/``), or evaluates the step
list before lowering (``casadi/``)."""
from __future__ import annotations

from pathlib import Path

import jinja2


def jinja_env(templates: Path) -> jinja2.Environment:
    """The Jinja2 environment of one backend's ``templates/`` folder (strict: an undefined name
    is an error, not an empty string)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates)), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False,
    )


def render_template(templates: Path, template: str, /, **context: object) -> str:
    """The file ``template`` of the folder ``templates`` rendered with ``context`` (any names,
    ``name`` and ``templates`` included)."""
    return jinja_env(templates).get_template(template).render(context)
