#!/usr/bin/env bash
# Quick start, command 2: set everything up (Chromium included), lint, type-check, build the
# documentation (mkdocs --strict, into site/), run every test.
# Extra arguments go to pytest, e.g. `./test.sh -k trajectory`.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh --with-browser
.venv/bin/ruff check src tests
.venv/bin/ruff format --check src tests
.venv/bin/mypy
NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict   # the documentation site: a broken link fails (no --quiet: it hides the warnings)
exec .venv/bin/pytest "$@"
