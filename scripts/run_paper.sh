#!/usr/bin/env bash
# The project's main job: set-up if needed, then the paper's scenario (docs/decisions.md, paper case)
# through the ROS 2 node graph in lockstep mode, recorded to MCAP, with summary.json and figures.
# Extra arguments go to the launcher (e.g. --out DIR, --mode realtime).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup_env.sh"
cd "$root"
. scripts/ros_env.sh --
# A bag is never overwritten: an earlier runs/paper is kept as runs/paper.<UTC time> (not when
# the caller chose another --out).
case " $* " in
  *" --out "*|*" --out="*) ;;
  *)
    if [ -e runs/paper ]; then
      kept="runs/paper.$(date -u +%Y%m%dT%H%M%SZ)"
      mv runs/paper "$kept"
      echo "run_paper: the previous run is kept in $kept" >&2
    fi
    ;;
esac
if [ -f scripts/run_scenario.py ]; then
  exec .venv/bin/python scripts/run_scenario.py scenarios/paper.yaml --out runs/paper "$@"
else
  exec .venv/bin/python scripts/run_inprocess.py scenarios/paper.yaml --out runs/paper "$@"
fi
