"""Command line: check or recover a damaged / unfinished bag without any ROS environment.

    python -m rov_msgs_py.recover_bag BAG_OR_MCAP [--out DIR]
    python -m rov_msgs_py.recover_bag BAG_OR_MCAP --check

BAG_OR_MCAP is a bag directory, its `.mcap`, or the `.mcap.part` a killed recorder left. Without
--out the bag is repaired in place (see `mcap_io.recover_bag`); with --out DIR the recovered bag
is written to DIR and the source is left alone. --check only verifies every CRC and record.
Prints one line on stdout; exit status 0 on success, 1 when --check finds damage, 2 on a user
error (missing file, not an MCAP file, nothing to recover, ...) with one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

from . import mcap_io

PROG = "recover_bag"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        print(f"{PROG}: {message} (usage: {PROG} BAG_OR_MCAP [--out DIR | --check])",
              file=sys.stderr)  # fmt: skip
        raise SystemExit(2)


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("path", metavar="BAG_OR_MCAP", help="bag directory, .mcap or .mcap.part")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--out", metavar="DIR", help="write the recovered bag to DIR")
    group.add_argument("--check", action="store_true", help="only verify CRCs and records")
    args = parser.parse_args(argv)
    try:
        if args.check:
            try:
                n = mcap_io.verify_bag(args.path)
            except mcap_io.BagCorruptError as e:
                print(f"{PROG}: {e}", file=sys.stderr)
                return 1
            print(f"{args.path}: ok, {n} messages, all CRCs valid")
            return 0
        report = mcap_io.recover_bag(args.path, args.out)
    except (OSError, ValueError) as e:  # BagCorruptError is a ValueError
        text = " ".join(str(e).split()) or type(e).__name__
        print(f"{PROG}: {text}", file=sys.stderr)
        return 2
    print(report.line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
