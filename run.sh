#!/usr/bin/env bash
# Quick start, command 1: set everything up, then run SwarmPaint's main job.
# Extra arguments go to the command, e.g. `./run.sh --drones 10`.
set -euo pipefail
cd "$(dirname "$0")"
bash scripts/setup.sh
exec .venv/bin/swarmpaint demo "$@"
