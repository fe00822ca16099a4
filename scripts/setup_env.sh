#!/usr/bin/env bash
# Creates (or refreshes) the project's virtual environment in .venv: the pinned dependencies of
# requirements.txt and the three ament_python packages installed editable. Idempotent and quiet when
# nothing changed. Needs only Python 3.11 with venv on a fresh Debian/Ubuntu machine.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python_bin="${PYTHON:-python3.11}"
command -v "$python_bin" >/dev/null 2>&1 || python_bin=python3
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv with $("$python_bin" --version)"
  "$python_bin" -m venv .venv
fi
stamp=.venv/.requirements.sha
want="$(cat requirements.txt ros_ws/src/*/setup.py ros_ws/src/*/package.xml | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing pinned dependencies (first run takes a few minutes)"
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -r requirements.txt
  for pkg in rov_msgs_py rov_control rov_sim rov_bringup; do
    .venv/bin/python -m pip install --quiet --no-deps --no-build-isolation -e "ros_ws/src/$pkg"
  done
  echo "$want" > "$stamp"
fi
