# The ROS environment of docs/decisions.md, environment. Two uses:
#
#   . scripts/ros_env.sh             this shell: the project's environment, a random private domain
#   . scripts/ros_env.sh RUN_DIR     this shell joins the graph of a run: ROS_DOMAIN_ID from
#                                    RUN_DIR/ros_domain_id (written by the launcher at start)
#   bash scripts/ros_env.sh RUN_DIR [-- CMD ...]
#                                    runs CMD (default: an interactive $SHELL) in that environment
#
# Sets ROS_DISTRO=jazzy (the wheels' distribution). DDS discovery never leaves loopback; the ament
# index resolves in the colcon install of the
# workspace (ros_ws/install, built by scripts/setup_env.sh: every project package, so `ros2 run
# <pkg> <exe>` and `ros2 interface show rov_interfaces/msg/CbfState` work) and in the venv (the ROS
# wheels). ROS_ENV_VENV overrides the venv, ROV_WS_INSTALL the install prefix.
_rov_env_main() {
  local root venv install pyver run_dir domain
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  venv="${ROS_ENV_VENV:-$root/.venv}"
  install="${ROV_WS_INSTALL:-$root/ros_ws/install}"
  run_dir=""
  # A first argument that looks like an option (a caller's own "$@" when sourced without
  # arguments, e.g. --fast) is not a run directory.
  if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
    run_dir="$1"
    shift
    if [ ! -f "$run_dir/ros_domain_id" ]; then
      echo "ros_env.sh: $run_dir/ros_domain_id not found: not a run directory of the launcher" >&2
      return 2
    fi
    domain="$(tr -d '[:space:]' < "$run_dir/ros_domain_id")"
    case "$domain" in
      ''|*[!0-9]*) echo "ros_env.sh: $run_dir/ros_domain_id = '$domain': not a domain id" >&2; return 2 ;;
    esac
    export ROS_DOMAIN_ID="$domain"
  fi
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  unset ROS_STATIC_PEERS
  # The distribution the wheels are (ros2 doctor's platform and package checks read it; a full
  # ROS install's setup.bash sets it too).
  export ROS_DISTRO=jazzy
  export ROS_VERSION=2
  export ROS_PYTHON_VERSION=3
  export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 101 ))}"
  pyver="$("$venv/bin/python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")' 2>/dev/null || echo 3.11)"
  export AMENT_PREFIX_PATH="$install:$venv"
  export PYTHONPATH="$install/lib/python$pyver/site-packages${PYTHONPATH:+:$PYTHONPATH}"
  export LD_LIBRARY_PATH="$install/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  export MPLBACKEND=Agg
  if [ -n "$run_dir" ]; then
    echo "ros_env.sh: attached to the graph of $run_dir (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)" >&2
  fi
  _ROV_ENV_REST=("$@")
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  # Executed: run a command (after --) or an interactive shell in the environment.
  set -euo pipefail
  _rov_env_main "$@" || exit $?
  set -- "${_ROV_ENV_REST[@]}"
  [ "${1:-}" = "--" ] && shift
  if [ $# -gt 0 ]; then
    exec "$@"
  fi
  exec "${SHELL:-bash}" -i
else
  _rov_env_main "$@" || return $?
  unset _ROV_ENV_REST
fi
