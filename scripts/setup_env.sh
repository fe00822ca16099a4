#!/usr/bin/env bash
# Creates (or refreshes) the project's environment, idempotent and quiet when nothing changed:
#   1. the virtual environment .venv: the pinned dependencies of requirements.txt (ROS 2 Jazzy
#      from its PyPI wheels, with the CMake/rosidl tool chain) and the four ament_python packages
#      installed editable;
#   2. the colcon workspace: every package of ros_ws/src (the interface package rov_interfaces and
#      the four Python packages) built with `colcon build --symlink-install --merge-install` into
#      ros_ws/install, the ament index that scripts/ros_env.sh points at.
# Needs Python 3.11 with venv, cmake and a C/C++ compiler (checked first; exit 2 names what is
# missing).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
missing=()
command -v cmake >/dev/null 2>&1 || missing+=("cmake")
{ command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1; } || missing+=("a C compiler (cc/gcc)")
{ command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1; } || missing+=("a C++ compiler (c++/g++)")
if [ ${#missing[@]} -gt 0 ]; then
  msg=""
  for m in "${missing[@]}"; do msg="${msg:+$msg, }$m"; done
  echo "[setup] missing: $msg (Debian/Ubuntu: apt-get install cmake g++)" >&2
  exit 2
fi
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
# The workspace: rebuilt when a manifest, build file, interface definition or the venv changed
# (Python sources are symlinked, so editing them needs no rebuild; the share/ files of rov_bringup
# are symlinked too, but a new file needs the rebuild that installs its link).
ws_stamp=ros_ws/install/.build.sha
ws_want="$(cat "$stamp" ros_ws/src/*/package.xml ros_ws/src/*/setup.py ros_ws/src/*/setup.cfg \
  ros_ws/src/rov_interfaces/CMakeLists.txt ros_ws/src/rov_interfaces/msg/*.msg \
  ros_ws/src/*/resource/* ros_ws/src/rov_bringup/launch/* ros_ws/src/rov_bringup/foxglove/* \
  ros_ws/src/rov_bringup/config/*/*.yaml ros_ws/src/rov_bringup/config/*/*/*.yaml \
  2>/dev/null | sha256sum | cut -d' ' -f1)"
if [ ! -f "$ws_stamp" ] || [ "$(cat "$ws_stamp")" != "$ws_want" ]; then
  echo "[setup] building the colcon workspace into ros_ws/install"
  rm -rf ros_ws/build ros_ws/install
  log=ros_ws/log/setup_build.txt
  mkdir -p ros_ws/log
  if ! env -u PYTHONPATH AMENT_PREFIX_PATH="$root/.venv" PATH="$root/.venv/bin:$PATH" \
      ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
      .venv/bin/colcon --log-base ros_ws/log build --symlink-install --merge-install \
      --base-paths ros_ws/src --build-base ros_ws/build --install-base ros_ws/install \
      --cmake-args -DPython3_EXECUTABLE="$root/.venv/bin/python" -DBUILD_TESTING=OFF \
      > "$log" 2>&1; then
    tail -n 40 "$log" >&2
    echo "[setup] colcon build failed: full output in $log" >&2
    exit 1
  fi
  echo "$ws_want" > "$ws_stamp"
fi
