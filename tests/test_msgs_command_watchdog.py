"""rov_msgs_py.command_watchdog: the last hop's rules, on injected clocks (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest
from rov_msgs_py.command_watchdog import (
    DROP_FUTURE,
    DROP_REPLAYED,
    DROP_STALE,
    MODE_COMMAND,
    MODE_HOLD,
    MODE_RETREAT,
    CommandWatchdog,
    CommandWatchdogParams,
    ModeTransitions,
    fallback_wrench,
)

S = 1_000_000_000
TOWARD = np.array([80.0, 1.0, 2.0, 0.1, 0.2, 0.3])  # a command pushing toward the pile


def test_fresh_command_then_retreat_then_hold() -> None:
    """The last command while younger than timeout_s, then retreat_force_n along -x for
    retreat_duration_s, then hold_force_n along -x; a fresh command ends the fallback."""
    p = CommandWatchdogParams(hold_force_n=20.0)
    assert p.timeout_s == 0.2  # three samples at 15 Hz (the module docstring says why)
    w = CommandWatchdog(p)
    t_out = S // 5
    assert w.offer(10 * S, TOWARD, arrival_ns=100 * S) is None
    np.testing.assert_array_equal(w.wrench(100 * S + t_out), TOWARD)  # 0.2 s: still fresh
    assert w.mode == MODE_COMMAND
    retreat = w.wrench(100 * S + t_out + 1)
    np.testing.assert_array_equal(retreat, [-200.0, 0, 0, 0, 0, 0])
    assert w.mode == MODE_RETREAT and w.retreats == 1
    np.testing.assert_array_equal(w.wrench(103 * S + t_out - 1), retreat)  # 3 s of retreat
    np.testing.assert_array_equal(w.wrench(103 * S + t_out), [-20.0, 0, 0, 0, 0, 0])
    assert w.mode == MODE_HOLD
    np.testing.assert_array_equal(w.wrench(1000 * S), [-20.0, 0, 0, 0, 0, 0])  # hold lasts
    assert w.offer(11 * S, TOWARD * 0.5, arrival_ns=1000 * S) is None
    np.testing.assert_array_equal(w.wrench(1000 * S), TOWARD * 0.5)
    assert w.mode == MODE_COMMAND and w.retreats == 1


def test_the_default_hold_is_zero_and_the_retreat_is_away_from_the_structure() -> None:
    p = CommandWatchdogParams()
    assert p.hold_force_n == 0.0 and p.retreat_force_n > 0.0
    tau = fallback_wrench(p.retreat_force_n)
    assert tau[0] < 0.0 and np.all(tau[1:] == 0.0)  # body -x: away from the pile


def test_stale_future_and_replayed_commands_are_dropped_never_applied() -> None:
    w = CommandWatchdog()
    clock = 50 * S
    assert w.offer(clock - S // 10, TOWARD, arrival_ns=0, clock_ns=clock) is None
    assert w.offer(clock - S, -TOWARD, arrival_ns=1, clock_ns=clock) == DROP_STALE
    assert w.offer(clock + S // 5, -TOWARD, arrival_ns=1, clock_ns=clock) == DROP_FUTURE
    assert w.offer(clock - S // 10, -TOWARD, arrival_ns=1, clock_ns=clock) == DROP_REPLAYED
    assert w.offer(clock - S // 5, -TOWARD, arrival_ns=1, clock_ns=clock) == DROP_REPLAYED
    np.testing.assert_array_equal(w.wrench(2), TOWARD)
    assert w.dropped == {DROP_STALE: 1, DROP_FUTURE: 1, DROP_REPLAYED: 2}
    # Lockstep: no clock, only the order.
    assert w.offer(clock, TOWARD, arrival_ns=3) is None


def test_a_stream_that_never_starts_is_a_stream_that_stopped() -> None:
    w = CommandWatchdog()
    np.testing.assert_array_equal(w.wrench(5 * S), np.zeros(6))  # not armed: idle
    w.start(5 * S)
    np.testing.assert_array_equal(w.wrench(5 * S + S // 5), np.zeros(6))
    assert w.wrench(5 * S + S // 2)[0] == -200.0 and w.mode == MODE_RETREAT


def test_parameters_validated_like_every_section() -> None:
    with pytest.raises(ValueError, match=r"command_watchdog.hold_force_n = 300.0: must be <="):
        CommandWatchdogParams(hold_force_n=300.0)
    with pytest.raises(ValueError, match=r"command_watchdog.timeout_s = 0.0: must be"):
        CommandWatchdogParams.from_dict({"timeout_s": 0.0})
    with pytest.raises(ValueError, match="unknown key"):
        CommandWatchdogParams.from_dict({"timeout": 1.0})
    with pytest.raises(ValueError, match="finite"):
        CommandWatchdog().offer(0, np.array([np.nan] * 6), 0)


def test_mode_transitions_report_a_change_once_and_remember_the_one_before() -> None:
    t = ModeTransitions(MODE_COMMAND)
    assert not t.to(MODE_COMMAND)
    assert t.to(MODE_RETREAT) and t.previous == MODE_COMMAND
    assert not t.to(MODE_RETREAT) and t.previous == MODE_RETREAT
    assert t.to(MODE_HOLD) and t.to(MODE_COMMAND) and t.previous == MODE_HOLD
    fallback = ModeTransitions(None)  # the filter's: None while the inputs are trusted
    assert fallback.to("retreat") and fallback.previous is None and not fallback.to("retreat")
