"""The launcher's check of a sensor's clock: header stamps against the publisher's own clock.

Every node of the chain copies the odometry stamp t_k into its outputs, so a sensor whose clock
jumps or drifts makes every downstream node look wrong: the reference source, the observer and
the controller reject the stamps (too old, in the future, out of order) and fall silent while
their inputs arrive, and a silence watchdog that only counts messages blames them (issue 18: a
5 s jump back of the sensor stamps was reported as ``reference_source`` and
``disturbance_observer`` silent). The launcher therefore judges the stamps of the topics that
*originate* time, the sensor outputs ``/rov/odometry`` and ``/rov/imu``, against the one clock
the sensor cannot shift: the DDS source timestamp of each message (the publishing process's
system clock when it wrote it; realtime only, where the sensors stamp with that clock):

* **offset**: stamp more than ``offset_limit_s`` behind or ahead of its source timestamp (a
  sensor clock offset, or the jump that started one);
* **jump back**: stamp earlier than the previous one on the topic;
* **duplicate**: the previous stamp again.

A fault starts an episode of the topic, reported once (the caller blames the topic's publisher),
which ends after ``clear_after_s`` without a fault; during it and that long after, the topic's
consumers are not blamed for falling silent (their inputs are not usable). rclpy 7.1 gives no
writer id with a message, so a fault seen while more than one writer publishes the topic (an
injected or foreign publisher besides the sensors) cannot be blamed on the sensors: it carries
the writer count and the caller reports it as a warning. No ROS imports.
"""

from __future__ import annotations

from dataclasses import dataclass, field

# More than the sensors' stamping-to-publication delay under load (a few ms, tens at worst) and
# less than what the control nodes still accept (stamp_window_s = 1 s): a 0.2 s offset is three
# 15 Hz samples of undeclared latency, which the safety filter already drops
# (max_sample_age_s, docs/nodes.md).
OFFSET_LIMIT_S = 0.2
JUMP_BACK = "jump_back"
DUPLICATE = "duplicate"
OFFSET = "offset"


@dataclass(frozen=True)
class StampFault:
    topic: str
    kind: str  # JUMP_BACK | DUPLICATE | OFFSET
    size_s: float  # by how much (0 for a duplicate); OFFSET: stamp minus source time
    stamp_ns: int
    writers: int = 1  # publishers of the topic when it was seen (> 1: not attributable)

    def text(self) -> str:
        if self.kind == JUMP_BACK:
            return f"{self.topic} stamps jumped back {self.size_s:.3f} s"
        if self.kind == DUPLICATE:
            return f"{self.topic} stamp {self.stamp_ns} ns repeated (duplicate)"
        where = "behind" if self.size_s < 0 else "ahead of"
        return (
            f"{self.topic} stamps {abs(self.size_s):.3f} s {where} the publisher's clock "
            f"(DDS source timestamp; limit {OFFSET_LIMIT_S:g} s)"
        )


@dataclass
class _Topic:
    last_stamp_ns: int | None = None
    last_fault_s: float | None = None
    faults: int = 0


@dataclass
class StampChecker:
    """Per topic: each message's stamp against its source timestamp and the previous stamp."""

    offset_limit_s: float = OFFSET_LIMIT_S
    clear_after_s: float = 1.0
    _topics: dict[str, _Topic] = field(default_factory=dict)

    def check(
        self,
        topic: str,
        stamp_ns: int,
        source_ns: int | None,
        now_s: float,
        writers: int = 1,
    ) -> StampFault | None:
        """The first fault of a new episode of ``topic`` (to report), else None; ``writers``:
        how many publishers the topic has now (recorded with the fault)."""
        t = self._topics.setdefault(topic, _Topic())
        fault = None
        last = t.last_stamp_ns
        if last is not None and stamp_ns < last:
            fault = StampFault(topic, JUMP_BACK, (last - stamp_ns) * 1e-9, stamp_ns, writers)
        elif last is not None and stamp_ns == last:
            fault = StampFault(topic, DUPLICATE, 0.0, stamp_ns, writers)
        elif source_ns is not None and source_ns > 0:
            offset_s = (stamp_ns - source_ns) * 1e-9
            if abs(offset_s) > self.offset_limit_s:
                fault = StampFault(topic, OFFSET, offset_s, stamp_ns, writers)
        t.last_stamp_ns = stamp_ns if t.last_stamp_ns is None else max(stamp_ns, t.last_stamp_ns)
        if fault is None:
            return None
        new_episode = t.last_fault_s is None or now_s - t.last_fault_s > self.clear_after_s
        t.last_fault_s = now_s
        t.faults += 1
        return fault if new_episode else None

    def faulty(self, now_s: float) -> set[str]:
        """Topics with a fault within the last ``clear_after_s``."""
        return {
            name
            for name, t in self._topics.items()
            if t.last_fault_s is not None and now_s - t.last_fault_s <= self.clear_after_s
        }

    def counts(self) -> dict[str, int]:
        return {name: t.faults for name, t in self._topics.items() if t.faults}
