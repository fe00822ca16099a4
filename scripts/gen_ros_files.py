#!/usr/bin/env python3
"""Write the files rov_bringup installs for the ROS tools (rov_bringup.ros_files): the launch
files, the installed scenarios' params files and the Foxglove layout, into ros_ws/src/rov_bringup.

    gen_ros_files.py           write them (and remove generated files no longer generated)
    gen_ros_files.py --check   exit 1 and list the differences if the tree is not up to date

After a change of the written files, `bash scripts/setup_env.sh` installs them
(share/rov_bringup/, docs/ros_tools.md).
"""

from __future__ import annotations

import sys

from rov_bringup import cli, ros_files


def main(argv: list[str] | None = None) -> int:
    p = cli.ArgumentParser(description=__doc__)
    p.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = p.parse_args(argv)
    if args.check:
        problems = ros_files.differences()
        for line in problems:
            print(line, file=sys.stderr)
        return 1 if problems else 0
    for path in ros_files.write_generated():
        print(f"wrote {path.relative_to(ros_files.REPO_ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(cli.run(main))
