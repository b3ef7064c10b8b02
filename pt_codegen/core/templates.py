"""Where the Jinja2 templates live and how they are rendered.

Every template sits in the repository's top-level ``templates/`` folder, one subfolder per
target (``c``, ``python``, ``fmu``, ``pil``, ``sweep``).  A wheel carries the same tree as
``pt_codegen/templates`` (hatchling's force-include, see pyproject.toml); a source checkout or
an editable install reads the top-level folder itself."""
from __future__ import annotations

from pathlib import Path

import jinja2

_PACKAGE = Path(__file__).resolve().parents[1]


def templates_root() -> Path:
    """The folder holding one subfolder of templates per target."""
    installed = _PACKAGE / "templates"
    return installed if installed.is_dir() else _PACKAGE.parent / "templates"


def templates_dir(target: str) -> Path:
    """The templates of ``target`` (``"c"``, ``"python"``, ``"fmu"``, ``"pil"``, ``"sweep"``)."""
    return templates_root() / target


def jinja_env(templates: Path) -> jinja2.Environment:
    """The Jinja2 environment of one target's templates folder (strict: an undefined name
    is an error, not an empty string)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates)), undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False,
    )


def render_template(templates: Path, template: str, /, **context: object) -> str:
    """The file ``template`` of the folder ``templates`` rendered with ``context`` (any names,
    ``name`` and ``templates`` included)."""
    return jinja_env(templates).get_template(template).render(context)
