# Sourced by the project's shell entry points: the ROS environment of docs/decisions.md, environment.
# DDS discovery never leaves loopback; each run picks its own ROS_DOMAIN_ID (launchers and tests
# override this default); ament index lookups resolve inside the virtual environment.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 101 ))}"
export AMENT_PREFIX_PATH="$(pwd)/.venv"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export MPLBACKEND=Agg
