#!/usr/bin/env bash
# Quick start, command 2: set everything up (Chromium included), lint, type-check, run every test.
# Extra arguments go to pytest, e.g. `./test.sh -k trajectory`.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh --with-browser
.venv/bin/ruff check src tests
.venv/bin/ruff format --check src tests
.venv/bin/mypy
exec .venv/bin/pytest "$@"
