"""rov_msgs_py.sample_sync: stamp-keyed matching, lagged inputs, ordering, timeouts (no ROS)."""

from __future__ import annotations

import numpy as np
from rov_msgs_py.sample_sync import StampSynchronizer
from rov_msgs_py.stamps import sample_time_ns

RATE_HZ = 15.0
TIMEOUT_NS = 500_000_000


def t(k: int) -> int:
    return sample_time_ns(k, RATE_HZ)


def observer_sync() -> StampSynchronizer:
    return StampSynchronizer(
        key="odom",
        matched=("imu",),
        lagged=("wrench",),
        lagged_initial={"wrench": 0.0},
        timeout_ns=TIMEOUT_NS,
    )


def test_lockstep_chain_pairs_sample_k_with_wrench_k_minus_1() -> None:
    sync = observer_sync()
    released = []
    for k in range(20):
        now = k * 10
        sync.add("odom", t(k), ("odom", k), now)
        assert sync.poll(now) == []  # imu_k still missing
        sync.add("imu", t(k), ("imu", k), now)
        out = sync.poll(now)
        assert len(out) == 1
        s = out[0]
        assert s.stamp_ns == t(k) and s.complete
        assert s.values["odom"] == ("odom", k) and s.values["imu"] == ("imu", k)
        # The command that acted over (t_{k-1}, t_k]: zero at k = 0, else the one stamped t_{k-1}.
        assert s.values["wrench"] == (0.0 if k == 0 else 100.0 + k - 1)
        released.append(s.stamp_ns)
        sync.add("wrench", t(k), 100.0 + k, now)  # the filter answers sample k
    assert released == [t(k) for k in range(20)]
    assert sync.timed_out_count == 0 and sync.pending_count == 0


def test_sample_waits_for_lagged_wrench_then_times_out_with_latest() -> None:
    sync = observer_sync()
    sync.add("odom", t(0), 0, 0)
    sync.add("imu", t(0), 0, 0)
    assert [s.stamp_ns for s in sync.poll(0)] == [t(0)]
    sync.add("wrench", t(0), 5.0, 0)
    sync.add("odom", t(1), 1, 0)
    sync.add("imu", t(1), 1, 0)
    assert sync.poll(0)[0].values["wrench"] == 5.0
    # Wrench for t1 never comes: sample 2 waits until the timeout, then uses the latest (5.0).
    sync.add("odom", t(2), 2, 1_000)
    sync.add("imu", t(2), 2, 1_000)
    assert sync.poll(1_000 + TIMEOUT_NS - 1) == []
    out = sync.poll(1_000 + TIMEOUT_NS)
    assert len(out) == 1 and out[0].missing == ("wrench",) and out[0].values["wrench"] == 5.0
    assert sync.timed_out_count == 1


def test_out_of_order_and_duplicates_rejected() -> None:
    sync = observer_sync()
    assert sync.add("odom", t(3), 3, 0).accepted
    r = sync.add("odom", t(2), 2, 0)
    assert not r.accepted and r.reason == "out_of_order"
    r = sync.add("odom", t(3), 3, 0)
    assert not r.accepted and r.reason == "duplicate"
    assert sync.add("imu", t(3), 3, 0).accepted
    assert not sync.add("imu", t(3), 3, 0).accepted
    assert not sync.add("nope", t(3), 3, 0).accepted
    assert len(sync.poll(0)) == 1
    # Anything for an already released stamp is late.
    assert sync.add("imu", t(3), 3, 0).reason in ("late", "duplicate")
    assert not sync.add("imu", t(1), 1, 0).accepted
    # The lagged wrench stamped with the released sample is still wanted.
    assert sync.add("wrench", t(3), 1.0, 0).accepted


def test_release_is_strictly_ordered_even_if_a_newer_sample_completes_first() -> None:
    sync = StampSynchronizer(key="odom", matched=("nom",), timeout_ns=TIMEOUT_NS)
    sync.add("odom", t(0), 0, 0)
    sync.add("odom", t(1), 1, 0)
    sync.add("nom", t(1), "n1", 0)
    assert sync.poll(10) == []  # head (t0) incomplete: nothing overtakes it
    out = sync.poll(TIMEOUT_NS)
    assert [s.stamp_ns for s in out] == [t(0), t(1)]
    assert out[0].missing == ("nom",) and out[0].values["nom"] is None  # nothing older exists
    assert out[1].complete and out[1].values["nom"] == "n1"


def test_random_interleaving_gives_the_same_pairs() -> None:
    # Each channel is in order (DDS keeps per-publisher order), the interleaving is random.
    rng = np.random.default_rng(7)
    n = 50
    channels = np.array(["odom"] * n + ["imu"] * n)
    rng.shuffle(channels)
    next_k = {"odom": 0, "imu": 0}
    sync = StampSynchronizer(key="odom", matched=("imu",), timeout_ns=TIMEOUT_NS)
    out = []
    for ch in channels:
        k = next_k[str(ch)]
        next_k[str(ch)] += 1
        assert sync.add(str(ch), t(k), k, 0).accepted
        out.extend(sync.poll(0))
    assert [s.values["odom"] for s in out] == list(range(n))
    assert all(s.complete and s.values["imu"] == s.values["odom"] for s in out)


def test_pending_bound_forces_release() -> None:
    sync = StampSynchronizer(key="odom", matched=("x",), timeout_ns=TIMEOUT_NS, max_pending=3)
    for k in range(5):
        sync.add("odom", t(k), k, 0)
    out = sync.poll(0)
    assert [s.values["odom"] for s in out] == [0, 1]
    assert sync.pending_count == 3


def test_future_stamp_on_matched_channel_waits_expires_and_blocks_nothing() -> None:
    sync = StampSynchronizer(key="odom", matched=("nom",), timeout_ns=TIMEOUT_NS, max_pending=4)
    bogus = t(100_000)
    assert sync.add("nom", bogus, "bogus", 0).accepted  # waits for a key that never comes
    for k in range(10):
        now = k * 1_000
        assert sync.add("odom", t(k), k, now).accepted
        assert sync.add("nom", t(k), f"n{k}", now).accepted  # older than the bogus one: fine
        out = sync.poll(now)
        assert [(s.stamp_ns, s.values["nom"], s.complete) for s in out] == [(t(k), f"n{k}", True)]
    assert sync.buffered_count("nom") == 2  # the fallback value and the waiting bogus stamp
    assert sync.next_deadline_ns() == TIMEOUT_NS  # the bogus entry's expiry
    sync.poll(TIMEOUT_NS)
    assert sync.expired_count == 1 and sync.buffered_count("nom") == 1
    assert sync.next_deadline_ns() is None


def test_waiting_set_is_bounded_dropping_the_farthest_future_first() -> None:
    sync = StampSynchronizer(key="odom", matched=("nom",), timeout_ns=TIMEOUT_NS, max_pending=3)
    for j in (50, 40, 30, 20, 1):
        sync.add("nom", t(j), j, 0)
    assert sync.buffered_count("nom") == 3 and sync.expired_count == 2
    sync.add("odom", t(1), 1, 0)
    assert sync.poll(0)[0].values["nom"] == 1  # the genuine next one survived the bound


def test_future_stamp_on_lagged_channel_does_not_block() -> None:
    sync = observer_sync()
    assert sync.add("wrench", t(5000), 9.9, 0).accepted
    for k in range(6):
        sync.add("odom", t(k), k, 0)
        sync.add("imu", t(k), k, 0)
        (s,) = sync.poll(0)
        assert s.complete and s.values["wrench"] == (0.0 if k == 0 else float(k - 1))
        assert sync.add("wrench", t(k), float(k), 0).accepted


# ---------------------------------------------------------------- stamp plausibility, reset
PERIOD_NS = t(1)  # one sample period, the default future tolerance
WINDOW_NS = 1_000_000_000


def checked_sync() -> StampSynchronizer:
    return StampSynchronizer(
        key="odom",
        matched=("nom",),
        timeout_ns=TIMEOUT_NS,
        future_tolerance_ns=PERIOD_NS,
        max_age_ns=WINDOW_NS,
    )


def test_future_stamp_is_rejected_counted_and_moves_no_floor() -> None:
    sync = checked_sync()
    clock = t(30)  # the receiver's clock (sim time or system clock)
    poisoned = clock + 1_000_000 * 1_000_000_000  # 1e6 s ahead
    for ch in ("odom", "nom"):
        r = sync.add(ch, poisoned, "bogus", 0, clock_ns=clock)
        assert not r.accepted and r.reason == "future_stamp"
    assert sync.rejected == {"future_stamp": 2} and sync.rejected_count == 2
    assert sync.pending_count == 0 and sync.buffered_count("nom") == 0
    assert sync.last_released_ns is None
    # Exactly one period ahead is still plausible (lockstep: /clock may trail the odometry by
    # one sample); one nanosecond more is not.
    assert not sync.add("odom", clock + PERIOD_NS + 1, 0, 0, clock_ns=clock).accepted
    assert sync.rejected["future_stamp"] == 3
    # The genuine samples after it go through untouched, one release each.
    for k in range(30, 40):
        assert sync.add("odom", t(k), k, 0, clock_ns=t(k)).accepted
        assert sync.add("nom", t(k), f"n{k}", 0, clock_ns=t(k)).accepted
        (s,) = sync.poll(0)
        assert s.complete and s.stamp_ns == t(k) and s.values["nom"] == f"n{k}"
    assert sync.released_count == 10 and sync.reset_count == 0
    assert sync.rejected_count == 3


def test_stamp_far_behind_the_clock_is_rejected_as_too_old() -> None:
    sync = checked_sync()
    clock = t(100)
    r = sync.add("odom", clock - WINDOW_NS - 1, 0, 0, clock_ns=clock)
    assert not r.accepted and r.reason == "too_old"
    assert sync.add("odom", clock - WINDOW_NS, 0, 0, clock_ns=clock).accepted  # on the edge
    assert sync.rejected == {"too_old": 1}


def test_without_a_clock_no_plausibility_check() -> None:
    sync = checked_sync()
    assert sync.add("odom", 10**18, 0, 0).accepted  # the caller passed no clock


def test_poisoned_floor_resets_after_the_timeout() -> None:
    # Without the clock check (a driver whose clock nobody knows) one far-future key stamp
    # would block every later sample; after a timeout with nothing released the sync resets.
    sync = StampSynchronizer(key="odom", matched=("nom",), timeout_ns=TIMEOUT_NS)
    poisoned = 1_000_000 * 1_000_000_000
    assert sync.add("odom", poisoned, "bogus", 0).accepted
    (s,) = sync.poll(TIMEOUT_NS)  # released (nominal missing) at its timeout
    assert s.stamp_ns == poisoned and s.missing == ("nom",)
    # Genuine samples are refused as out of order while the block is younger than the timeout.
    now = TIMEOUT_NS
    for k in range(5):
        now += PERIOD_NS
        r = sync.add("odom", t(k), k, now)
        assert not r.accepted and r.reason == "out_of_order"
    assert sync.rejected["out_of_order"] == 5 and sync.reset_count == 0
    # Nothing accepted or released for a whole timeout: the next genuine sample resets it.
    now = TIMEOUT_NS + TIMEOUT_NS
    assert sync.add("odom", t(8), 8, now).accepted
    assert sync.reset_count == 1 and sync.last_released_ns is None
    assert sync.add("nom", t(8), "n8", now).accepted
    (s,) = sync.poll(now)
    assert s.complete and s.stamp_ns == t(8) and s.values["nom"] == "n8"
    assert sync.add("odom", t(9), 9, now).accepted  # order is kept from the new floor on
    assert not sync.add("odom", t(8), 8, now).accepted


def test_duplicates_and_single_stragglers_never_reset() -> None:
    sync = checked_sync()
    assert sync.add("odom", t(5), 5, 0).accepted
    sync.add("nom", t(5), "n5", 0)
    assert len(sync.poll(0)) == 1
    # Lockstep resends of the last sample long after it: duplicates, no reset.
    assert sync.add("odom", t(5), 5, 10 * TIMEOUT_NS).reason == "duplicate"
    assert sync.reset_count == 0
    # A late nominal for a released sample is "late", not a fault, and not a reset either.
    assert sync.add("nom", t(5), "again", 10 * TIMEOUT_NS).reason in ("late", "duplicate")
    assert sync.add("nom", t(4), "old", 10 * TIMEOUT_NS).reason == "late"
    assert sync.reset_count == 0


def test_short_deadline_keeps_an_early_matched_message_for_the_expiry() -> None:
    sync = StampSynchronizer(key="odom", matched=("nom",), timeout_ns=20, expiry_ns=TIMEOUT_NS)
    assert sync.add("nom", t(0), "n0", 0).accepted  # before its odometry
    assert sync.poll(1_000) == []  # past the deadline, within the expiry: still waiting
    sync.add("odom", t(0), 0, 1_000)
    (s,) = sync.poll(1_000)
    assert s.complete and s.values["nom"] == "n0"


# ---------------------------------------------------------------- approximate (IMU) channel
MS = 1_000_000
TOL_NS = 50 * MS  # imu_tolerance_s default: below the 66.7 ms odometry period


def imu_sync(**kwargs: int) -> StampSynchronizer:
    return StampSynchronizer(
        key="odom", approximate={"imu": TOL_NS}, timeout_ns=TIMEOUT_NS, **kwargs
    )


def test_imu_is_the_latest_at_or_before_the_odometry_stamp() -> None:
    sync = imu_sync()
    base = 10_000 * MS
    for s in (-23, -13, -3, 7):  # 100 Hz, the last one after t_k
        assert sync.add("imu", base + s * MS, s, 0).accepted
    assert sync.add("odom", base, "o0", 0).accepted
    (s0,) = sync.poll(0)
    assert s0.complete and s0.values["imu"] == -3 and s0.stamps["imu"] == base - 3 * MS
    # Released t_k keeps the +7 ms message (after t_k, never used for it) and the newest one at
    # or before t_k (-3 ms); the older two are gone.
    assert sync.buffered_count("imu") == 2
    # The next odometry 66.7 ms later: the +7 ms message is 59.7 ms old, beyond the tolerance:
    # the sample waits, and the next IMU (+67 ms, after t_{k+1}) does not qualify either.
    t1 = base + t(1)
    sync.add("odom", t1, "o1", 0)
    assert sync.add("imu", base + 67 * MS, 67, 0).accepted
    assert sync.poll(0) == []
    sync.add("imu", base + 57 * MS, 57, 0)  # 9.7 ms before t_{k+1}, arrives late: taken
    (s1,) = sync.poll(0)
    assert s1.complete and s1.values["imu"] == 57
    assert sync.timed_out_count == 0


def test_imu_stamped_after_the_sample_is_kept_for_the_next_one() -> None:
    sync = imu_sync()
    sync.add("odom", t(0), "o0", 0)
    sync.add("imu", t(0) + 20 * MS, "after", 20 * MS)  # after t_0: not for t_0
    sync.add("odom", t(1), "o1", 67 * MS)  # t_1 - 46.7 ms: within the tolerance of t_1
    assert sync.poll(TIMEOUT_NS - 1) == []  # samples go out in stamp order: t_0 first
    s0, s1 = sync.poll(TIMEOUT_NS)
    assert s0.missing == ("imu",) and s0.values["imu"] is None and s0.stamps["imu"] is None
    assert s1.complete and s1.values["imu"] == "after"
    assert s1.stamps["imu"] == t(0) + 20 * MS


def test_imu_with_the_odometry_stamp_waits_for_the_exact_one() -> None:
    # The simulator's sensors node stamps the IMU exactly like the odometry: the previous IMU is
    # one period (66.7 ms) old, beyond the 50 ms tolerance, so every sample waits for its own.
    sync = imu_sync()
    for k in range(30):
        # Both arrival orders: IMU after its odometry (even k), before it (odd k).
        if k % 2:
            sync.add("imu", t(k), k, 0)
        sync.add("odom", t(k), k, 0)
        if not k % 2:
            assert sync.poll(0) == []  # the IMU of t_{k-1} does not qualify
            sync.add("imu", t(k), k, 0)
        (s,) = sync.poll(0)
        assert s.complete and s.values["imu"] == k and s.stamps["imu"] == t(k)
    assert sync.buffered_count("imu") <= 2 and sync.timed_out_count == 0


def test_imu_at_1khz_with_jitter_bounded_memory_exact_choices() -> None:
    rng = np.random.default_rng(3)
    sync = imu_sync()
    imu_stamps = np.sort(np.arange(1, 10_000) * MS + rng.integers(-400_000, 400_000, 9_999))
    odom_stamps = [t(k) + int(rng.integers(-5 * MS, 5 * MS)) for k in range(1, 149)]
    i = 0
    most = 0
    for k, tk in enumerate(odom_stamps):
        # Every IMU measured up to 2 ms after t_k has arrived when the odometry t_k does.
        while i < len(imu_stamps) and imu_stamps[i] <= tk + 2 * MS:
            assert sync.add("imu", int(imu_stamps[i]), int(imu_stamps[i]), k).accepted
            most = max(most, sync.buffered_count("imu"))
            i += 1
        sync.add("odom", tk, k, k)
        (s,) = sync.poll(k)
        expected = int(imu_stamps[imu_stamps <= tk].max())
        assert s.complete and s.values["imu"] == expected and s.stamps["imu"] == expected
    # 1000 Hz against 15 Hz: about 67 messages between two odometry samples, never thousands.
    assert most <= 80 and sync.buffered_count("imu") <= 4
    assert sync.expired_count == 0 and sync.rejected_count == 0


def test_imu_stops_samples_time_out_with_the_last_imu() -> None:
    sync = imu_sync()
    sync.add("imu", t(0), "i0", 0)
    sync.add("odom", t(0), 0, 0)
    assert sync.poll(0)[0].complete
    now = 0
    for k in range(1, 4):  # the IMU has stopped; odometry goes on
        now += PERIOD_NS
        sync.add("odom", t(k), k, now)
        assert sync.poll(now + TIMEOUT_NS - 1) == []
        (s,) = sync.poll(now + TIMEOUT_NS)
        # Released after the timeout, flagged, with the last IMU (the node logs its age).
        assert s.missing == ("imu",) and s.values["imu"] == "i0" and s.stamps["imu"] == t(0)
    assert sync.timed_out_count == 3


def test_odometry_stops_no_samples_and_the_imu_buffer_is_bounded() -> None:
    sync = imu_sync(max_buffered=100)
    sync.add("imu", t(0), "i0", 0)
    sync.add("odom", t(0), 0, 0)
    sync.poll(0)
    for j in range(1, 301):  # 300 ms of 1 kHz IMU, no odometry
        assert sync.add("imu", t(0) + j * MS, j, j * MS).accepted
        assert sync.poll(j * MS) == []
    assert sync.buffered_count("imu") == 100  # oldest dropped first
    assert sync.expired_count == 201  # 301 held - 100 (the t_0 message counts too)
    # After the expiry (the timeout) without odometry, the waiting messages are dropped.
    assert sync.poll(300 * MS + TIMEOUT_NS) == []
    assert sync.buffered_count("imu") == 0
    assert sync.released_count == 1


def test_imu_stragglers_late_rejected_and_stale_duplicates() -> None:
    sync = imu_sync()
    sync.add("imu", t(10) - 5 * MS, "a", 0)
    sync.add("odom", t(10), 10, 0)
    assert sync.poll(0)[0].values["imu"] == "a"
    # At or before the released t_10: no later sample can pick it (each picks after its own
    # previous odometry stamp), so it is late, like a matched message.
    for stamp in (t(10) - TOL_NS, t(10) - 1 * MS, t(10)):
        r = sync.add("imu", stamp, "old", 0)
        assert not r.accepted and r.reason == "late"
    assert sync.buffered_count("imu") == 1  # "a", the fallback of a sample that times out
    # Out-of-order IMU stamps ahead of the key are fine: the choice is by stamp.
    sync.add("imu", t(11) - 2 * MS, "b", 0)
    sync.add("imu", t(11) - 9 * MS, "c", 0)
    assert sync.add("imu", t(11) - 2 * MS, "again", 0).reason == "duplicate"
    sync.add("odom", t(11), 11, 0)
    assert sync.poll(0)[0].values["imu"] == "b"


def test_imu_stamped_like_jittered_odometry_waits_for_its_own() -> None:
    # The simulator's sensors in realtime: IMU and odometry share the stamp of a timer that can
    # fire late, so two samples may be only 20 ms apart, well within the tolerance. The IMU of
    # sample k-1 is still never taken for sample k (it is not after t_{k-1}).
    sync = imu_sync()
    stamps = [0, 90 * MS, 110 * MS, 200 * MS, 215 * MS]
    for k, tk in enumerate(stamps):
        sync.add("odom", tk, k, 0)  # the odometry first, its IMU right behind it
        assert sync.poll(0) == []
        sync.add("imu", tk, k, 0)
        (s,) = sync.poll(0)
        assert s.complete and s.values["imu"] == k and s.stamps["imu"] == tk
    assert sync.timed_out_count == 0


def test_imu_slower_than_the_odometry_leaves_samples_without_one() -> None:
    # One IMU at 10 ms serves sample t_1 = 20 ms; sample t_2 = 40 ms (30 ms later than it, within
    # the tolerance) may not reuse it: it waits and times out with it as the latest.
    sync = imu_sync()
    sync.add("imu", 10 * MS, "i", 0)
    sync.add("odom", 20 * MS, 1, 0)
    assert sync.poll(0)[0].values["imu"] == "i"
    sync.add("odom", 40 * MS, 2, 0)
    assert sync.poll(TIMEOUT_NS - 1) == []
    (s,) = sync.poll(TIMEOUT_NS)
    assert s.missing == ("imu",) and s.values["imu"] == "i"


def test_imu_future_stamp_rejected_against_the_clock() -> None:
    sync = imu_sync(future_tolerance_ns=PERIOD_NS, max_age_ns=WINDOW_NS)
    clock = t(30)
    r = sync.add("imu", clock + 1_000 * 1_000_000_000, "bogus", 0, clock_ns=clock)
    assert not r.accepted and r.reason == "future_stamp"
    r = sync.add("imu", clock - WINDOW_NS - 1, "old", 0, clock_ns=clock)
    assert not r.accepted and r.reason == "too_old"
    assert sync.buffered_count("imu") == 0


def test_approximate_channel_arguments_are_checked() -> None:
    import pytest

    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        StampSynchronizer(key="odom", approximate={"imu": -1})
    with pytest.raises(ValueError, match="unique"):
        StampSynchronizer(key="odom", matched=("imu",), approximate={"imu": 1})
    with pytest.raises(ValueError, match="max_buffered"):
        StampSynchronizer(key="odom", approximate={"imu": 1}, max_buffered=0)
