#!/usr/bin/env bash
# Sets up everything SwarmPaint needs on a fresh machine, and does nothing when it is already done:
# a virtual environment in .venv with the pinned packages of pyproject.toml, Debian's Chromium for
# the browser tests (when run as root or with sudo), three.js for the operator screen (from npm),
# and the MediaPipe hand model file (built from a pinned PyPI wheel, see docs/hand-tracking.md).
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating the virtual environment .venv"
  "$PY" -m venv .venv
fi

stamp=.venv/.setup-stamp
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "setup: installing Python packages (pinned in pyproject.toml)"
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e ".[dev]"
  echo "$want" > "$stamp"
fi

if [ "${1:-}" = "--with-browser" ] && ! command -v chromium >/dev/null 2>&1; then
  echo "setup: installing Debian's Chromium (browser tests, operator screen)"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q chromium
fi

bash scripts/build_ui.sh
.venv/bin/swarmpaint hand-model ensure
