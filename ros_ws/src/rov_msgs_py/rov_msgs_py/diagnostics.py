"""Node health for ``/diagnostics``: from a node's counters and flags to (level, message,
key-values). No ROS imports; the publishing is ``rov_msgs_py.node_health``.

A node owns one :class:`NodeHealth`. It declares its conditions once (name -> level while the
condition holds, and what it means), switches them with :meth:`NodeHealth.set`, counts rejected
input messages by ``"<channel> <reason>"`` (the synchroniser's rejection reasons, ``non-finite``,
...), notes the steady-clock arrival of each input (:meth:`NodeHealth.seen`) and keeps any other
values worth showing (:attr:`NodeHealth.values`). :meth:`NodeHealth.report` turns that into one
:class:`Report`:

* level: the highest level of the active conditions; WARN as well while inputs were rejected
  since the previous periodic report, or while an input that did arrive has not come for
  ``stale_after_s`` (steady clock); OK otherwise;
* message: ``"ok"`` or the active conditions' texts, highest level first;
* key-values: every condition (``"true"``/``"false"``), rejected counts by reason (cumulative),
  input ages, and the node's values, all as strings (DiagnosticStatus.values).

Nothing here reads or changes what the control math sees.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

# diagnostic_msgs/DiagnosticStatus levels (bytes in the message).
OK = 0
WARN = 1
ERROR = 2
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}

# The condition every node on sim time has: no /clock message yet.
CLOCK_MISSING = "clock_missing"
CLOCK_MISSING_TEXT = (
    "use_sim_time is true and no /clock received: sim time stands at 0, sim-time timeouts do "
    "not run"
)


@dataclass(frozen=True)
class Condition:
    level: int
    text: str


# The condition of a node that pairs its inputs by stamp (rov_msgs_py.sample_sync) and, after
# its sync_timeout_s, goes on with the latest ones (the observer and the nominal controller).
INPUTS_LATE = Condition(WARN, "last sample incomplete within sync_timeout_s: latest used")


@dataclass(frozen=True)
class Report:
    level: int
    message: str
    values: tuple[tuple[str, str], ...]

    def value(self, key: str) -> str | None:
        return dict(self.values).get(key)


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


@dataclass
class NodeHealth:
    """The health counters of one node (see the module docstring)."""

    conditions: Mapping[str, Condition]
    stale_after_s: float = 2.0
    active: dict[str, bool] = field(default_factory=dict)
    rejected: Counter[str] = field(default_factory=Counter)
    values: dict[str, Any] = field(default_factory=dict)
    _last_seen_s: dict[str, float] = field(default_factory=dict)
    _rejected_at_report: int = 0

    def __post_init__(self) -> None:
        self.conditions = {CLOCK_MISSING: Condition(WARN, CLOCK_MISSING_TEXT), **self.conditions}
        for name in self.conditions:
            self.active.setdefault(name, False)

    def set(self, name: str, on: bool) -> None:
        if name not in self.conditions:
            raise KeyError(f"condition {name!r} not declared (known: {', '.join(self.conditions)})")
        self.active[name] = bool(on)

    def reject(self, channel: str, reason: str) -> None:
        self.rejected[f"{channel} {reason}"] += 1

    def seen(self, channel: str, now_s: float) -> None:
        """An input of ``channel`` accepted at steady time ``now_s``."""
        self._last_seen_s[channel] = now_s

    def stale_inputs(self, now_s: float) -> list[str]:
        return sorted(c for c, t in self._last_seen_s.items() if now_s - t > self.stale_after_s)

    def level(self, now_s: float) -> int:
        """The level :meth:`report` would give, without building the key-values (per sample)."""
        level = max((c.level for n, c in self.conditions.items() if self.active.get(n)), default=OK)
        if level < WARN and (
            sum(self.rejected.values()) > self._rejected_at_report or self.stale_inputs(now_s)
        ):
            level = WARN
        return level

    def report(self, now_s: float, periodic: bool = False) -> Report:
        """The report at steady time ``now_s``; ``periodic`` (the once-a-second one) starts a new
        window for "inputs rejected recently"."""
        level = OK
        texts: list[tuple[int, str]] = []
        for name, cond in self.conditions.items():
            if self.active.get(name):
                level = max(level, cond.level)
                texts.append((cond.level, cond.text))
        total_rejected = sum(self.rejected.values())
        if total_rejected > self._rejected_at_report:
            level = max(level, WARN)
            texts.append((WARN, f"{total_rejected - self._rejected_at_report} input message(s) "
                                "rejected"))  # fmt: skip
        stale = self.stale_inputs(now_s)
        if stale:
            level = max(level, WARN)
            texts.append((WARN, f"stale input(s): {', '.join(stale)}"))
        if periodic:
            self._rejected_at_report = total_rejected
        texts.sort(key=lambda lt: -lt[0])
        message = "; ".join(t for _, t in texts) if texts else "ok"
        kv: list[tuple[str, str]] = [(name, _fmt(bool(self.active.get(name)))) for name in
                                     self.conditions]  # fmt: skip
        kv.append(("rejected total", str(total_rejected)))
        kv.extend((f"rejected {k}", str(n)) for k, n in sorted(self.rejected.items()))
        kv.append(("stale inputs", ", ".join(stale)))
        kv.extend(
            (f"input age {c} [s]", _fmt(now_s - t)) for c, t in sorted(self._last_seen_s.items())
        )
        kv.extend((k, _fmt(v)) for k, v in self.values.items())
        return Report(level, message, tuple(kv))
