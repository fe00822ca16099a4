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


def _start(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rov_control.cbf_safety_filter_node", "--ros-args", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _one_line(proc: subprocess.CompletedProcess[str]) -> str:
    """The process failed as a user error: status 2, exactly one line on stderr, no traceback."""
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def _loader_error(change: dict[str, object]) -> str:
    """The scenario loader's message for the same value in scenarios/paper.yaml."""
    import copy
    from pathlib import Path

    from rov_bringup.scenario import scenario_from_dict
    from rov_msgs_py.scenario_file import read_scenario_dict

    raw = copy.deepcopy(read_scenario_dict(Path(__file__).parents[1] / "scenarios/paper.yaml"))
    for dotted, value in change.items():
        *parents, key = dotted.split(".")
        leaf = raw
        for part in parents:
            leaf = leaf[part]
        leaf[key] = value
    with pytest.raises(ValueError) as info:
        scenario_from_dict(raw)
    return str(info.value)


@pytest.mark.parametrize(
    ("override", "change"),
    [
        ("control.cbf.delta_1_m:=1.0", {"control.cbf.delta_1_m": 1.0}),
        (
            "control.thrust_limits:=[120.0, 500.0, 500.0, 100.0, 100.0, 100.0]",
            {"control.thrust_limits": [120.0, 500.0, 500.0, 100.0, 100.0, 100.0]},
        ),
    ],
)
def test_envelope_refused_at_start_up_like_the_scenario_loader(
    override: str, change: dict[str, object], ros_domain_id
) -> None:
    """delta_1 on the structure side of x1 = 0 and a surge limit below the disturbance bound
    (the jet's 150 N included): refused through --ros-args with the scenario loader's words."""
    line = _one_line(_start(["-p", override], ros_domain_id.env))
    assert line.endswith("invalid parameter: " + _loader_error(change)), line


def test_unknown_parameter_is_an_error_at_start_up(ros_domain_id, tmp_path) -> None:
    path = tmp_path / "typo.yaml"
    path.write_text("/**:\n  ros__parameters:\n    odometry_timout_s: 1.0\n")
    line = _one_line(_start(["--params-file", str(path)], ros_domain_id.env))
    assert "parameter odometry_timout_s: unknown parameter of node cbf_safety_filter" in line
    assert "did you mean odometry_timeout_s" in line
    line = _one_line(_start(["-p", "control.cbf.t1:=0.02"], ros_domain_id.env))
    assert "parameter control.cbf.t1: unknown" in line


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("/**:\n  ros__parameters:\n    odometry_timeout_s: [1, 2\n", "YAML syntax"),
        ("- just\n- a list\n", "must be a mapping of node names to ros__parameters"),
        ("/**:\n  odometry_timeout_s: 1.0\n", "must hold a mapping 'ros__parameters'"),
    ],
)
def test_params_file_errors_are_one_line(text: str, expected: str, ros_domain_id, tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    line = _one_line(_start(["--params-file", str(path)], ros_domain_id.env))
    assert f"params file {path}" in line and expected in line


def test_a_bad_value_on_the_command_line_is_one_line(ros_domain_id) -> None:
    line = _one_line(_start(["-p", "odometry_timeout_s:=[1"], ros_domain_id.env))
    assert "-p odometry_timeout_s:=[1" in line
