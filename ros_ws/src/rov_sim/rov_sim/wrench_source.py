"""The simulator's log line for a foreign ``/rov/wrench`` writer: what actually happens, on the
topic as the graph names it. Pure text, no ROS imports.

What happens (docs/running.md, command integrity in the simulator): while a writer of another
node is matched, the simulator applies only the continuation of the stream it followed before
(writer sequence number + 1 per message) and refuses every other message. So when it has a stream
to follow, the filter keeps acting and only the foreign writer is ignored. Without one (the foreign
writer was there before the first accepted command, or the executor delivers no sequence numbers,
as rclpy's EventsExecutor of a composed process) every message is refused while the foreign writer
is matched: lockstep holds the previous wrench and counts missed deadlines, realtime holds it
up to ``realtime_max_command_age_s`` and then applies zero.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["foreign_writer_line"]


def foreign_writer_line(
    topic: str, writers: Sequence[str], source_node: str, following_stream: bool
) -> str:
    """One error line naming ``topic`` (the resolved name, e.g. ``/rov2/rov/wrench``), the
    foreign ``writers`` and what the simulator does about them."""
    who = ", ".join(writers)
    head = f"{topic}: foreign publisher(s) {who} besides {source_node!r}:"
    if following_stream:
        return (
            f"{head} their messages are refused; the simulator keeps applying {source_node!r}'s"
            " stream (by its writer sequence numbers)"
        )
    return (
        f"{head} no stream of {source_node!r} to follow (none accepted yet, or no sequence"
        " numbers): every message is refused while they are matched; lockstep holds the previous"
        " wrench (missed deadlines), realtime holds it up to realtime_max_command_age_s, then zero"
    )
