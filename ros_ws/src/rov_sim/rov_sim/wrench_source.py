"""The simulator's log line for a foreign ``/rov/wrench`` writer: what actually happens, on the
topic as the graph names it. Pure text, no ROS imports.

What happens (docs/running.md, command integrity in the simulator): rclpy 7.1 gives no writer
GID, so a message cannot be attributed to its writer. In lockstep only the command stamped for
the awaited sample is applied, which a writer stamping with its own clock never hits: the
filter's commands keep acting. In realtime every message is refused while a foreign writer is
matched, and the command watchdog retreats (away from the structure) and then holds: a fail-safe
stop, not a choice between the writers. (Following the filter's writer sequence numbers, the
earlier rule, was hijacked in the fault campaign: 5 s into a run an attacker at 100 messages a
second caught up with the filter's numbers, its 1e9 N command was applied clipped to +500 N
toward the structure and the bow crossed the face.)
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["foreign_writer_line"]


def foreign_writer_line(
    topic: str, writers: Sequence[str], source_node: str, realtime: bool
) -> str:
    """One error line naming ``topic`` (the resolved name, e.g. ``/rov2/rov/wrench``), the
    foreign ``writers`` and what the simulator does about them."""
    who = ", ".join(writers)
    head = f"{topic}: foreign publisher(s) {who} besides {source_node!r}:"
    if not realtime:
        return (
            f"{head} only the command stamped for the awaited sample is applied (lockstep): "
            f"{source_node!r}'s commands keep acting"
        )
    return (
        f"{head} every message is refused while they are matched (no writer id to tell them "
        "apart): the command watchdog retreats away from the structure, then holds"
    )
