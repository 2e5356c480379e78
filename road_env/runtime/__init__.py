"""Streaming road recovery from a gain file (:mod:`road_env.gainfile`), observer or
tyre-force (:mod:`road_env.runtime.tyre_force_stage`).

* :class:`StreamingRecoverer` -- the Python API: ``push(accel, times, speed)`` returns the
  ``(time, road)`` rows completed so far, ``finish()`` the last ones, ``save_state`` /
  ``from_state`` to stop and resume exactly;
* ``python -m road_env.runtime --gains FILE [--input CSV|-] [--output CSV|-]`` -- the
  command line (:mod:`road_env.runtime.cli`; ``--help`` documents it).
"""

from road_env.runtime.recoverer import (
    STATE_FORMAT,
    STATE_VERSION,
    BadSampleError,
    StreamingRecoverer,
)

__all__ = ["STATE_FORMAT", "STATE_VERSION", "BadSampleError", "StreamingRecoverer"]
