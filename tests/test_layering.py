"""The stages depend one way only (docs/development.md): a lower stage never imports a higher one."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "swarmpaint"
BASE = {"config", "errors", "files", "parsing", "signals"}
ALLOWED: dict[str, set[str]] = {
    "trajectory": BASE,
    "vehicles": BASE,
    "perception": BASE,
    "swarm": BASE | {"trajectory", "vehicles"},
    "gestures": BASE | {"perception"},
    "session": BASE | {"gestures", "perception", "trajectory", "swarm", "vehicles"},
    "bus": BASE | {"trajectory", "swarm", "vehicles"},
    "experiments": BASE
    | {"gestures", "perception", "trajectory", "swarm", "vehicles", "session", "bus", "study"},
    "ui": BASE | {"gestures", "perception", "trajectory", "swarm", "vehicles", "session", "study"},
    "study": BASE | {"gestures", "perception", "trajectory", "swarm", "vehicles", "session"},
}


def _imported_stages(path: Path) -> set[str]:
    stages = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "swarmpaint" and len(parts) > 1:
                stages.add(parts[1])
    return stages


@pytest.mark.parametrize("stage", sorted(ALLOWED))
def test_stage_imports_only_lower_stages(stage: str) -> None:
    files = sorted((PACKAGE / stage).rglob("*.py"))
    assert files, f"stage {stage} has no modules"
    for path in files:
        wrong = _imported_stages(path) - ALLOWED[stage] - {stage}
        assert not wrong, f"{path.relative_to(PACKAGE)} imports {sorted(wrong)}"


def test_every_stage_is_classified() -> None:
    stages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert stages == set(ALLOWED) | {"app"}
