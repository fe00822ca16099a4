"""Node start-up validation: a bad parameter exits non-zero naming the parameter."""

from __future__ import annotations

import subprocess
import sys

import pytest

CASES = [
    ("rov_control.cbf_safety_filter_node", "control.cbf.t1_s:=-1.0", "control.cbf.t1_s"),
    ("rov_control.cbf_safety_filter_node", "control.mode:=bogus", "control.mode"),
    (
        "rov_control.disturbance_observer_node",
        "control.observer.a_per_s:=0.0",
        "control.observer.a_per_s",
    ),
    # One sample period (1/15 s) or more would let the previous IMU serve the next sample.
    ("rov_control.disturbance_observer_node", "imu_tolerance_s:=0.07", "imu_tolerance_s"),
    ("rov_control.nominal_controller_node", "control.cbf_typo:=1.0", "control.cbf_typo"),
    ("rov_control.reference_source_node", "reference.heave_speed_m_s:=-0.06", "heave_speed_m_s"),
    ("rov_sim.simulator_node", "time_mode:=lockstep", "scenario_file"),  # no scenario given
    ("rov_sim.sensors_node", "seed:=-5", "scenario_file"),
]


@pytest.mark.parametrize(("module", "override", "name"), CASES)
def test_bad_parameter_exits_with_its_name(
    module: str, override: str, name: str, ros_domain_id
) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", module, "--ros-args", "-p", override],
        env=ros_domain_id.env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert name in proc.stderr
