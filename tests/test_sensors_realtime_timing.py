"""rov_sim.realtime_timing: the realtime loop's latency is the modelled one whenever the chain
answers within the sensors' lead (docs/running.md, realtime timing)."""

from __future__ import annotations

import numpy as np
import pytest
from rov_sim.realtime_timing import CommandSchedule, MeasurementSchedule

STEP_NS = 16_666_667  # a 60 Hz physics step, rounded as stamps are
PERIOD_NS = 66_666_667  # 15 Hz
DELAY_NS = 66_666_667  # one sample of measurement latency
LEAD_NS = 33_333_333  # two physics steps


def truth_stamps(n: int, t0_ns: int = 1_700_000_000_000_000_000) -> list[int]:
    """Stamps of a 60 Hz truth stream, each rounded to the nanosecond independently."""
    return [t0_ns + round(k * 1e9 / 60.0) for k in range(n)]


def test_samples_are_every_fourth_truth_and_published_lead_before_the_latency_ends() -> None:
    sched: MeasurementSchedule[int] = MeasurementSchedule(
        PERIOD_NS, DELAY_NS - LEAD_NS, STEP_NS // 2
    )
    taken, published = [], []
    stamps = truth_stamps(41)
    for i, t in enumerate(stamps):
        if sched.is_sample(t):
            taken.append(i)
            sched.push(t, i)
        published += [(i, item) for item in sched.due(t)]
    assert taken == list(range(0, 41, 4))
    # Sample taken at truth i is published at truth i + 2 (33 ms later), not i + 4.
    assert published == [(i + 2, i) for i in range(0, 39, 4)]


def test_a_stalled_truth_stream_restarts_the_grid_instead_of_a_burst() -> None:
    sched: MeasurementSchedule[int] = MeasurementSchedule(PERIOD_NS, 0, STEP_NS // 2)
    stamps = truth_stamps(100)
    resumed = stamps[:9] + stamps[50:]  # 41 steps (0.68 s) missing
    taken = [stamps.index(t) for t in resumed if sched.is_sample(t)]
    # The grid restarts at the first truth after the gap: no catch-up burst.
    assert taken == [0, 4, 8, *range(50, 100, 4)]


def test_commands_act_from_stamp_plus_latency_and_are_held() -> None:
    sched = CommandSchedule(DELAY_NS, STEP_NS // 2)
    stamps = truth_stamps(30)
    applied = []
    for i, t in enumerate(stamps):
        if i % 4 == 2:  # the answer to the sample of truth i - 2 arrives 33 ms after it
            assert not sched.offer(stamps[i - 2], np.full(6, float(i - 2)))
        applied.append(sched.take(t)[0])
    # Zero until the first command is due (truth 4 = stamp 0 + 66.7 ms), then each held 4 steps.
    expected = [0.0] * 4 + [float(4 * (k // 4)) for k in range(26)]
    assert applied == expected


def test_a_late_command_is_counted_and_acts_from_the_next_step() -> None:
    sched = CommandSchedule(DELAY_NS, STEP_NS // 2)
    stamps = truth_stamps(12)
    for t in stamps[:6]:
        sched.take(t)  # steps 0..5 integrated
    assert sched.offer(stamps[0], np.ones(6))  # due at step 4: already past
    assert sched.late == 1
    assert sched.take(stamps[6])[0] == 1.0
    assert not sched.offer(stamps[4], np.full(6, 2.0))  # due at step 8
    assert [sched.take(t)[0] for t in stamps[7:10]] == [1.0, 2.0, 2.0]


def test_random_chain_latency_within_the_lead_gives_the_lockstep_sequence() -> None:
    """With the sensors' lead and the command schedule, any answer time within the lead leaves
    the applied sequence exactly the lockstep one: command of sample k on [t_k + D, t_(k+1) + D)."""
    rng = np.random.default_rng(7)
    meas: MeasurementSchedule[int] = MeasurementSchedule(
        PERIOD_NS, DELAY_NS - LEAD_NS, STEP_NS // 2
    )
    cmd = CommandSchedule(DELAY_NS, STEP_NS // 2)
    stamps = truth_stamps(400)
    in_flight: list[tuple[int, int]] = []  # (arrival step, index of the sample's truth)
    applied = []
    for i, t in enumerate(stamps):
        if meas.is_sample(t):
            meas.push(t, i)
        for sample in meas.due(t):
            # The chain answers within the step of publication or the next (< the 2-step lead).
            in_flight.append((i + int(rng.integers(0, 2)), sample))
        for _, sample in [f for f in in_flight if f[0] == i]:
            cmd.offer(stamps[sample], np.full(6, float(sample)))
        applied.append(cmd.take(t)[0])
    lockstep = [0.0] * 4 + [float(4 * ((k - 4) // 4)) for k in range(4, 400)]
    assert applied == lockstep
    assert cmd.late == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [((0, 0, 0), "period must be > 0"), ((PERIOD_NS, -1, 0), "period must be > 0")],
)
def test_measurement_schedule_refuses_bad_arguments(
    args: tuple[int, int, int], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        MeasurementSchedule(*args)


def test_command_schedule_refuses_a_negative_delay() -> None:
    with pytest.raises(ValueError, match="must be >= 0"):
        CommandSchedule(-1, 0)
