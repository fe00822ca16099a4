"""Independent, reproducible random streams drawn from the one scenario seed."""

from __future__ import annotations

import numpy as np

__all__ = ["stream_seed"]

# Independent random streams from the one scenario seed: if waves and sensor noise both called
# default_rng(seed) they would draw from the same bit stream. Fixed stream ids keep a run
# reproducible and let a stream be added without changing the others.
_STREAMS = {"waves": 1, "sensors": 2, "tether": 3, "misc": 4}


def stream_seed(seed: int, stream: str) -> int:
    """A 63-bit seed for `stream` derived from the scenario seed (numpy SeedSequence spawn key)."""
    if stream not in _STREAMS:
        raise ValueError(f"stream = {stream!r}: must be one of {', '.join(_STREAMS)}")
    ss = np.random.SeedSequence(int(seed), spawn_key=(_STREAMS[stream],))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
