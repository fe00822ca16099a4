#!/usr/bin/env python3
"""Run a scenario through the ROS 2 node graph: ``rov_bringup.run_scenario_cli`` (the same
program as ``ros2 run rov_bringup run_scenario``); ``--help`` lists the options, docs/running.md
and docs/ros_tools.md explain them."""

from __future__ import annotations

from rov_bringup.run_scenario_cli import entry

if __name__ == "__main__":
    entry()
