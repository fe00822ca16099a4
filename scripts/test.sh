#!/usr/bin/env bash
# The project's test command: set-up if needed, ruff lint + format check, then the whole pytest
# suite (or, with --fast, its unit tier).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup_env.sh"
cd "$root"
. scripts/ros_env.sh --
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# --fast: only the unit tier (no ROS process, no long simulation), for the edit-test loop.
if [ "${1:-}" = "--fast" ]; then
  shift
  exec .venv/bin/python -m pytest -m unit "$@"
fi
exec .venv/bin/python -m pytest "$@"
