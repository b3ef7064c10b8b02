"""Rewrite the generated part of a Markdown page: the text between two marker comments."""
from __future__ import annotations

import re
from pathlib import Path


def replace_block(doc: Path, begin: str, end: str, section: str, title: str) -> None:
    """Put ``section`` between ``begin`` and ``end`` in ``doc`` (prose outside them is kept);
    append the markers if absent, and create ``doc`` with ``# title`` if it does not exist."""
    text = doc.read_text(encoding="utf-8") if doc.is_file() else f"# {title}\n\n"
    block = f"{begin}\n{section}{end}"
    if begin in text and end in text:
        text = re.sub(re.escape(begin) + r".*?" + re.escape(end), lambda _: block, text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text, encoding="utf-8")
