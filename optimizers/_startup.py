"""A line at once, and one every few seconds, while a command's imports load (stdlib only).

``python -m optimizers.compare`` spends seconds importing numpy, scipy and gymnasium before
its own progress can start (10 s measured on 2 cores under a load of 6). Started from the
package's ``__init__`` when the command runs, before those imports, this says so on stderr
and keeps saying so until :func:`stop` (the command's own progress takes over).
"""

from __future__ import annotations

import sys
import threading
import time

__all__ = ["running_command", "start", "stop"]

_stop = threading.Event()
_started: list[float] = []


def start(label: str, heartbeat_s: float = 5.0) -> None:
    """Write ``label: starting`` to stderr now, and a line every ``heartbeat_s`` when stderr
    is not a terminal, until :func:`stop`."""
    if _started:
        return
    _started.append(time.perf_counter())
    sys.stderr.write(f"{label}: starting (loading numpy, scipy, gymnasium)\n")
    sys.stderr.flush()
    if sys.stderr.isatty():
        return

    def beat() -> None:
        while not _stop.wait(heartbeat_s):
            sys.stderr.write(f"{label}: [{time.perf_counter() - _started[0]:9.1f} s]      "
                             f"... still loading\n")
            sys.stderr.flush()

    threading.Thread(target=beat, daemon=True, name="optimizers.startup").start()


def stop() -> None:
    """Stop the heartbeat (the command's progress takes over)."""
    _stop.set()


def running_command(*modules: str) -> bool:
    """Whether this process is ``python -m <module>`` for one of ``modules``, still being
    set up (``sys.argv[0]`` is ``-m`` while the module's package imports), without
    ``--quiet`` or ``--help``."""
    argv = list(getattr(sys, "orig_argv", []))
    if not sys.argv or sys.argv[0] != "-m" or "-m" not in argv:
        return False
    i = argv.index("-m")
    command, rest = argv[i + 1:i + 2], set(argv[i + 2:])
    return bool(command) and command[0] in modules and not {"--quiet", "--help", "-h"} & rest
