"""MkDocs build hooks of the SwarmPaint documentation (``hooks:`` in ``mkdocs.yml``).

The configuration page holds a marker where the reference table goes; the table is made here from
the code (:func:`swarmpaint.app.commands.config.to_markdown`, the output of ``swarmpaint config
--markdown``), so the documentation lists exactly the fields, defaults, units and meanings of the
version it is built from and can never drift from it.
"""

from __future__ import annotations

from typing import Any

from swarmpaint import config
from swarmpaint.app.commands.config import to_markdown

CONFIG_MARKER = "<!-- swarmpaint-config-reference -->"


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """Put the configuration reference table in place of its marker."""
    if CONFIG_MARKER not in markdown:
        return markdown
    return markdown.replace(CONFIG_MARKER, to_markdown(config.Config()))
