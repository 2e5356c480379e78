"""Shared helpers of the runtime's tests."""

from __future__ import annotations

import numpy as np

from road_env.runtime import StreamingRecoverer


def run_in_chunks(gain_file, accel: np.ndarray, times: np.ndarray,
                  sizes: list[int]) -> np.ndarray:
    """The runtime's rows for ``accel`` pushed in chunks of ``sizes`` samples (the rest in
    one last chunk), then finished."""
    recoverer = StreamingRecoverer(gain_file)
    pieces, start = [], 0
    for size in [*sizes, len(times)]:
        stop = min(start + size, len(times))
        pieces.append(recoverer.push(accel[start:stop], times[start:stop]))
        start = stop
    return np.vstack([*pieces, recoverer.finish()])
