"""The README and the documentation site hang together.

``mkdocs build --strict`` (in ``test.sh``) checks the links between the pages in ``docs/``; these
tests check what it cannot see: the README's links into ``docs/`` and the configuration reference
that the build makes from the code.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from types import ModuleType

from swarmpaint import config
from swarmpaint.app.commands.config import to_markdown

ROOT = Path(__file__).resolve().parents[1]


def _hooks() -> ModuleType:
    spec = importlib.util.spec_from_file_location("mkdocs_hooks", ROOT / "scripts/mkdocs_hooks.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_readme_link_into_docs_names_a_file_that_exists() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\((docs/[^)#\s]+)", readme)
    assert len(targets) >= 10  # the picture and the page links
    missing = [t for t in targets if not (ROOT / t).is_file()]
    assert missing == []


def test_the_configuration_page_gets_a_row_for_every_field() -> None:
    hooks = _hooks()
    page = (ROOT / "docs/configuration.md").read_text(encoding="utf-8")
    assert page.count(hooks.CONFIG_MARKER) == 1
    built = hooks.on_page_markdown(page, page=None)
    assert hooks.CONFIG_MARKER not in built
    assert to_markdown(config.Config()) in built
    rows = [line for line in built.splitlines() if line.startswith("| `")]
    assert len(rows) == len(config.describe())
    assert "| `swarm.r0_m` | `0.45` | m | repulsion range |" in rows


def test_pages_without_the_marker_are_left_alone() -> None:
    text = "# Gestures\n\nno table here\n"
    assert _hooks().on_page_markdown(text, page=None) == text
