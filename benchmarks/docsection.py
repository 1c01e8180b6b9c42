"""Benchmarks write their results into docs/*.md, each into its own "## " section only."""
from __future__ import annotations

import re
from pathlib import Path

ACCURACY_TITLE = "# Accuracy on the shared benchmark"


def replace_section(doc: Path, heading: str, body: str, title: str) -> None:
    """Replace the section that starts with `heading` (a "## " line) up to the next one, or add it.

    `title` is the document's first line when the file does not exist yet.
    """
    text = doc.read_text() if doc.is_file() else f"{title}\n"
    section = f"{heading}\n\n{body.strip()}\n"
    pattern = re.compile(rf"^{re.escape(heading)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text).rstrip("\n") + "\n"
    else:
        text = text.rstrip("\n") + "\n\n" + section
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(text)
