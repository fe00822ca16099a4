"""Stamp-keyed input synchronisation for the control nodes (docs/decisions.md, time; no rclpy).

Every output of the graph carries the stamp of the sensor sample it was computed from, so a node
that combines several inputs must combine the ones that belong to the same sample t_k, not the
latest of each. This module keeps that bookkeeping out of the node modules and testable without
ROS:

- the *key* channel (``/rov/odometry``) defines the samples t_k, one per message;
- *matched* channels must carry exactly the stamp t_k (``/rov/imu``, ``/rov/reference``, ...);
- *lagged* channels must carry the stamp of the previous key sample t_{k-1}: the zero-order-hold
  command that acted over (t_{k-1}, t_k] (``/rov/wrench`` for the observer, docs/decisions.md D6).
  The
  first sample uses a given initial value (the vehicle starts with zero thrust);
- *approximate* channels are independent streams at their own rate (``/rov/imu`` from a real
  driver at 100-1000 Hz, never stamped like the odometry): sample t_k takes the latest message
  stamped in (t_{k-1}, t_k] and not older than t_k - tolerance, where t_{k-1} is the previous
  key stamp (none for the first sample). A message stamped after t_k is never used for t_k but
  is kept for the later samples; a message stamped at or before the last released sample can
  serve no later one and is rejected as late, like a matched message; once t_k is released
  only the newest message at or before t_k is kept (the "latest" of a timed-out sample), so
  memory stays bounded at any rate. The lower end t_{k-1} makes a stream stamped exactly like
  the key (the simulator's sensors node, lockstep and realtime) match only its own sample,
  whatever the spacing of the stamps: the sample waits for the exact stamp, so lockstep stays
  deterministic, and a jittered realtime timer (two stamps less than the tolerance apart)
  cannot hand sample k the IMU of sample k-1. It also means every sample gets a measurement
  taken after the previous one: the stream must run at least at the key rate.
  Latest-at-or-before rather than an average over the window: it is released the moment one
  qualifying message is there (an average would have to wait for the window to close, up to
  one stream period of extra latency), it never looks into the future of t_k, and it is the
  point sample the observer's eq. (7) is written for.

Samples are released strictly in stamp order. The oldest pending sample is released as soon as
all its inputs are present; if it has waited longer than the timeout (measured on whatever clock
the caller passes in, normally the steady wall clock) it is released anyway with the latest value
seen on each missing channel and the missing channels listed, so the node can log and flag it.
Stamps are integer nanoseconds, so equality is exact.

Stamp plausibility (docs/nodes.md, "Time and staleness"): when the caller passes the receiver's
clock (``clock_ns``: sim time in lockstep, the system clock in realtime) a message stamped more
than ``future_tolerance_ns`` ahead of it, or more than ``max_age_ns`` behind it, is rejected and
counted before it can touch any stamp floor. As a last resort a synchroniser whose key channel
keeps being refused as out of order while nothing has been accepted or released for
``timeout_ns`` resets its floors, so that one poisoned stamp cannot block it forever.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["AddResult", "StampSynchronizer", "SyncedSample", "sample_time_s"]


def sample_time_s(t_ns: int) -> float:
    """Seconds of an integer-ns stamp, computed exactly as rov_sim.closed_loop does (t_ns * 1e-9)
    so that the graph and the in-process runner feed bit-identical times to the math."""
    return int(t_ns) * 1e-9


# Rejection reasons returned by StampSynchronizer.add (the node logs them, throttled).
ACCEPTED = "accepted"
REJECT_UNKNOWN_CHANNEL = "unknown_channel"
REJECT_OUT_OF_ORDER = "out_of_order"  # stamp not newer than the newest key, or already released
REJECT_DUPLICATE = "duplicate"  # a second message with the same stamp on the same channel
REJECT_LATE = "late"  # a non-key message for a sample that was already released
REJECT_FUTURE = "future_stamp"  # stamped too far ahead of the receiver's clock
REJECT_TOO_OLD = "too_old"  # stamped too far behind the receiver's clock


@dataclass(frozen=True)
class AddResult:
    """Outcome of :meth:`StampSynchronizer.add`; ``accepted`` is False for a rejected message."""

    accepted: bool
    reason: str


@dataclass(frozen=True)
class SyncedSample:
    """One sample t_k with a value per channel.

    ``missing`` lists the channels whose value for t_k never arrived before the timeout; their
    entry in ``values`` is the latest older value of that channel, or None if there was none.
    ``stamps`` holds the stamp of the message each channel's value came from (None: none, or
    the lagged initial value), so a node can log how old an approximate channel's value was.
    """

    stamp_ns: int
    values: Mapping[str, Any]
    missing: tuple[str, ...] = ()
    stamps: Mapping[str, int | None] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return not self.missing


@dataclass
class _Pending:
    stamp_ns: int
    prev_key_stamp_ns: int | None  # stamp of the key message before this one (lagged channels)
    arrival_ns: int
    key_value: Any


@dataclass
class _Channel:
    # stamp -> (value, arrival_ns on the timeout clock)
    by_stamp: dict[int, tuple[Any, int]] = field(default_factory=dict)


class StampSynchronizer:
    """Collect messages on named channels and release one :class:`SyncedSample` per key stamp.

    Robustness rules (a single bogus message must not stall the node):

    - only the key channel and released samples move the stamp floors: a non-key message is
      rejected only if it is older than the last *released* sample, never because another
      message on its channel carried a newer (possibly bogus, far-future) stamp;
    - a non-key message stamped after the newest key stamp waits for its key in a pending set
      bounded to ``max_pending`` per channel (the farthest-future entry goes first) and expires
      after ``expiry_ns`` (default ``timeout_ns``) if no key message with its stamp arrived;
    - an approximate channel (``approximate``: name -> tolerance in ns) holds at most
      ``max_buffered`` messages (the oldest goes first: at 1 kHz the newest are the ones the
      next key sample needs).
    """

    def __init__(
        self,
        key: str,
        matched: Sequence[str] = (),
        lagged: Sequence[str] = (),
        lagged_initial: Mapping[str, Any] | None = None,
        approximate: Mapping[str, int] | None = None,
        timeout_ns: int = 500_000_000,
        max_pending: int = 64,
        future_tolerance_ns: int | None = None,
        max_age_ns: int | None = None,
        expiry_ns: int | None = None,
        max_buffered: int = 2048,
    ) -> None:
        approx = {name: int(tol) for name, tol in (approximate or {}).items()}
        names = [key, *matched, *lagged, *approx]
        if len(set(names)) != len(names):
            raise ValueError(f"channel names must be unique, got {names}")
        if timeout_ns <= 0:
            raise ValueError(f"timeout_ns = {timeout_ns}: must be > 0")
        if max_pending < 1:
            raise ValueError(f"max_pending = {max_pending}: must be >= 1")
        if max_buffered < 1:
            raise ValueError(f"max_buffered = {max_buffered}: must be >= 1")
        for name, tol in approx.items():
            if tol < 0:
                raise ValueError(f"approximate[{name!r}] = {tol} ns: tolerance must be >= 0")
        self.key = key
        self.matched = tuple(matched)
        self.lagged = tuple(lagged)
        self.approximate: dict[str, int] = approx
        self.max_buffered = int(max_buffered)
        initial = dict(lagged_initial or {})
        unknown = sorted(set(initial) - set(self.lagged))
        if unknown:
            raise ValueError(f"lagged_initial has channels that are not lagged: {unknown}")
        self._lagged_initial = initial
        for name, v in (("future_tolerance_ns", future_tolerance_ns), ("max_age_ns", max_age_ns)):
            if v is not None and v < 0:
                raise ValueError(f"{name} = {v}: must be >= 0")
        self.timeout_ns = int(timeout_ns)
        # How long a non-key message stamped ahead of the newest key waits for it (default the
        # timeout; longer for a short-deadline consumer whose key may arrive after the others).
        self.expiry_ns = self.timeout_ns if expiry_ns is None else int(expiry_ns)
        self.max_pending = int(max_pending)
        self.future_tolerance_ns = None if future_tolerance_ns is None else int(future_tolerance_ns)
        self.max_age_ns = None if max_age_ns is None else int(max_age_ns)
        self._channels: dict[str, _Channel] = {
            n: _Channel() for n in (*self.matched, *self.lagged, *self.approximate)
        }
        self._lagged_set = frozenset(self.lagged)
        self._pending: list[_Pending] = []
        self._last_key_stamp_ns: int | None = None
        self._last_released_ns: int | None = None
        self.released_count = 0
        self.timed_out_count = 0
        self.expired_count = 0
        self.reset_count = 0
        # reason -> number of rejected messages (every reason of add(), duplicates included)
        self.rejected: dict[str, int] = {}
        # Timeout-clock instant of the last accepted key or released sample (reset rule).
        self._last_progress_ns: int | None = None

    @property
    def last_released_ns(self) -> int | None:
        return self._last_released_ns

    @property
    def pending_count(self) -> int:
        return len(self._pending)

    def buffered_count(self, channel: str) -> int:
        """Messages held on a non-key channel (matched, waiting, or kept as the fallback)."""
        return len(self._channels[channel].by_stamp)

    def next_deadline_ns(self) -> int | None:
        """Timeout-clock instant at which :meth:`poll` has work without new input (the oldest
        pending sample times out or a waiting message expires); None when nothing waits."""
        deadlines = [p.arrival_ns + self.timeout_ns for p in self._pending[:1]]
        for ch in self._channels.values():
            for stamp, (_v, arrival) in ch.by_stamp.items():
                if self._ahead_of_key(stamp):
                    deadlines.append(arrival + self.expiry_ns)
        return min(deadlines) if deadlines else None

    @property
    def rejected_count(self) -> int:
        return sum(self.rejected.values())

    def _reject(self, reason: str) -> AddResult:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return AddResult(False, reason)

    def check_stamp(self, stamp_ns: int, clock_ns: int | None) -> str | None:
        """The plausibility rejection reason of a stamp against the receiver's clock, or None."""
        if clock_ns is None:
            return None
        tol, age = self.future_tolerance_ns, self.max_age_ns
        # Ahead of the clock or of the newest accepted key, whichever is later: in lockstep the
        # receiver's /clock can trail the samples it gates (a lost or late /clock message), and a
        # genuine sample is never more than one period after the previous one.
        ahead_of = (
            clock_ns if self._last_key_stamp_ns is None else max(clock_ns, self._last_key_stamp_ns)
        )
        if tol is not None and stamp_ns > ahead_of + tol:
            return REJECT_FUTURE
        if age is not None and stamp_ns < clock_ns - age:
            return REJECT_TOO_OLD
        return None

    def reset(self) -> None:
        """Forget every floor, pending sample and buffered value (counters are kept)."""
        self._pending.clear()
        for ch in self._channels.values():
            ch.by_stamp.clear()
        self._last_key_stamp_ns = None
        self._last_released_ns = None
        self._last_progress_ns = None
        self.reset_count += 1

    def add(
        self, channel: str, stamp_ns: int, value: Any, now_ns: int, clock_ns: int | None = None
    ) -> AddResult:
        """Offer one message; ``now_ns`` is the arrival time on the timeout clock, ``clock_ns``
        the receiver's clock the stamp is checked against (None: no plausibility check)."""
        stamp_ns = int(stamp_ns)
        now_ns = int(now_ns)
        if channel != self.key and channel not in self._channels:
            return self._reject(REJECT_UNKNOWN_CHANNEL)
        implausible = self.check_stamp(stamp_ns, clock_ns)
        if implausible is not None:
            return self._reject(implausible)
        if channel == self.key:
            last = self._last_key_stamp_ns
            if last is not None and stamp_ns <= last:
                if stamp_ns == last:
                    return self._reject(REJECT_DUPLICATE)
                progress = self._last_progress_ns
                if progress is None or now_ns - progress < self.timeout_ns:
                    return self._reject(REJECT_OUT_OF_ORDER)
                # Blocked for a whole timeout by a floor no genuine sample can pass: start over.
                self.reset()
            self._pending.append(_Pending(stamp_ns, self._last_key_stamp_ns, now_ns, value))
            self._last_key_stamp_ns = stamp_ns
            self._last_progress_ns = now_ns
            return AddResult(True, ACCEPTED)
        ch = self._channels[channel]
        # A lagged message stamped t_{k-1} is still needed after sample k-1 was released.
        floor = self._last_released_ns
        tolerance = self.approximate.get(channel)
        if floor is not None:
            # An approximate message at or before the last released sample is useless too: every
            # later sample picks from after its own previous key stamp, >= that release.
            too_old = stamp_ns < floor if channel in self._lagged_set else stamp_ns <= floor
            if too_old:
                return self._reject(REJECT_LATE)
        if stamp_ns in ch.by_stamp:
            return self._reject(REJECT_DUPLICATE)
        ch.by_stamp[stamp_ns] = (value, int(now_ns))
        if tolerance is not None:
            while len(ch.by_stamp) > self.max_buffered:
                del ch.by_stamp[min(ch.by_stamp)]
                self.expired_count += 1
        else:
            self._bound(ch)
        return AddResult(True, ACCEPTED)

    def poll(self, now_ns: int) -> list[SyncedSample]:
        """Release, in stamp order, every sample that is complete or has timed out."""
        out: list[SyncedSample] = []
        while self._pending:
            head = self._pending[0]
            missing = self._missing(head)
            overdue = now_ns - head.arrival_ns >= self.timeout_ns
            overflow = len(self._pending) > self.max_pending
            if missing and not (overdue or overflow):
                break
            self._pending.pop(0)
            out.append(self._release(head, missing))
            self._last_progress_ns = now_ns
        self._expire(now_ns)
        return out

    def _ahead_of_key(self, stamp_ns: int) -> bool:
        return self._last_key_stamp_ns is None or stamp_ns > self._last_key_stamp_ns

    def _needed_stamp(self, channel: str, pending: _Pending) -> int | None:
        if channel in self._lagged_set:
            return pending.prev_key_stamp_ns
        return pending.stamp_ns

    def _approximate_stamp(self, name: str, ch: _Channel, pending: _Pending) -> int | None:
        """Stamp of the message an approximate channel gives a pending sample t_k: the latest
        in (t_{k-1}, t_k] and >= t_k - tolerance; None when there is none (yet)."""
        t_k = pending.stamp_ns
        lo = t_k - self.approximate[name]
        prev = pending.prev_key_stamp_ns
        window = [s for s in ch.by_stamp if lo <= s <= t_k and (prev is None or s > prev)]
        return max(window) if window else None

    def _missing(self, pending: _Pending) -> tuple[str, ...]:
        missing = []
        for name, ch in self._channels.items():
            if name in self.approximate:
                if self._approximate_stamp(name, ch, pending) is None:
                    missing.append(name)
                continue
            stamp = self._needed_stamp(name, pending)
            if stamp is None:
                if name not in self._lagged_initial:
                    missing.append(name)
            elif stamp not in ch.by_stamp:
                missing.append(name)
        return tuple(missing)

    def _release(self, pending: _Pending, missing: tuple[str, ...]) -> SyncedSample:
        values: dict[str, Any] = {self.key: pending.key_value}
        used: dict[str, int | None] = {self.key: pending.stamp_ns}
        for name, ch in self._channels.items():
            stamp = self._needed_stamp(name, pending)
            if name in self.approximate and name not in missing:
                used[name] = self._approximate_stamp(name, ch, pending)
            elif name in missing:
                used[name] = self._latest_stamp_not_after(ch, pending.stamp_ns)
            elif stamp is None:
                used[name] = None
                values[name] = self._lagged_initial[name]
                continue
            else:
                used[name] = stamp
            values[name] = None if used[name] is None else ch.by_stamp[used[name]][0]
        self._last_released_ns = pending.stamp_ns
        for ch in self._channels.values():
            self._prune(ch)
        self.released_count += 1
        if missing:
            self.timed_out_count += 1
        return SyncedSample(pending.stamp_ns, values, missing, used)

    @staticmethod
    def _latest_stamp_not_after(ch: _Channel, stamp_ns: int) -> int | None:
        older = [s for s in ch.by_stamp if s <= stamp_ns]
        return max(older) if older else None

    def _prune(self, ch: _Channel) -> None:
        # Keep the newest value at or before the last release (needed by a lagged channel and
        # as the "latest" fallback of a timed-out sample), drop everything older.
        floor = self._last_released_ns
        if floor is None:
            return
        old = sorted(s for s in ch.by_stamp if s <= floor)
        for s in old[:-1]:
            del ch.by_stamp[s]

    def _bound(self, ch: _Channel) -> None:
        # Messages waiting for a key that has not come: at most max_pending per channel, and
        # the farthest-future one is the first to go (a bogus stamp, not the next genuine one).
        ahead = [s for s in ch.by_stamp if self._ahead_of_key(s)]
        while len(ahead) > self.max_pending:
            drop = max(ahead)
            ahead.remove(drop)
            del ch.by_stamp[drop]
            self.expired_count += 1

    def _expire(self, now_ns: int) -> None:
        for ch in self._channels.values():
            stale = [
                s
                for s, (_v, arrival) in ch.by_stamp.items()
                if self._ahead_of_key(s) and now_ns - arrival >= self.expiry_ns
            ]
            for s in stale:
                del ch.by_stamp[s]
                self.expired_count += 1
