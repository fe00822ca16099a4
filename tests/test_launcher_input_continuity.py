"""The launcher's liveness watchdog blames a silent node only while its inputs have delivered
without a gap for the whole silence limit (rov_bringup.graph_run.InputContinuity): a node
starved by an upstream dropout that just ended is not silent (the fault campaign's odometry
dropout blamed the reference source and the observer 1.5 s after the odometry came back)."""

from __future__ import annotations

from rov_bringup.graph_run import InputContinuity


def test_a_gap_restarts_the_continuity_and_steady_arrivals_keep_it() -> None:
    c = InputContinuity(gap_s=1.0)
    assert c.continuous_for("/rov/odometry", 5.0) == 0.0  # nothing yet
    # 15 Hz from t = 0 to 10 s: continuous since the first message.
    for k in range(151):
        c.update({"/rov/odometry": (k + 1, k / 15.0)})
    assert c.continuous_for("/rov/odometry", 10.0) == 10.0
    # A 1.5 s dropout, then the stream is back: continuous only since its return.
    c.update({"/rov/odometry": (152, 11.5)})
    assert abs(c.continuous_for("/rov/odometry", 11.6) - 0.1) < 1e-9
    for k in range(1, 30):
        c.update({"/rov/odometry": (152 + k, 11.5 + k / 15.0)})
    assert abs(c.continuous_for("/rov/odometry", 13.5) - 2.0) < 1e-9
    # A loop that sees no new message (same last time) is no gap.
    c.update({"/rov/odometry": (181, 11.5 + 29 / 15.0)})
    assert abs(c.continuous_for("/rov/odometry", 13.5) - 2.0) < 1e-9


def test_a_gap_of_exactly_the_limit_or_less_is_no_gap() -> None:
    c = InputContinuity(gap_s=1.0)
    c.update({"/rov/imu": (1, 0.0)})
    c.update({"/rov/imu": (2, 1.0)})  # 1.0 s apart: not more than the limit
    assert c.continuous_for("/rov/imu", 2.0) == 2.0
    c.update({"/rov/imu": (3, 2.01)})  # 1.01 s apart: a gap
    assert abs(c.continuous_for("/rov/imu", 3.0) - 0.99) < 1e-9
