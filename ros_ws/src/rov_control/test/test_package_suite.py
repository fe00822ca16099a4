"""`colcon test` entry point: this package's share of the repository's tests/ suite."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from package_suites import run_package_suite


def test_package_suite() -> None:
    assert run_package_suite("rov_control") == 0
