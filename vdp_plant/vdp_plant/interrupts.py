"""Ctrl-C and SIGTERM held off while a bag's records are written.

The `vdp` command and the bench turn both signals into KeyboardInterrupt, which Python
raises at whatever line the main thread is on (the direct backend writes its bags there).
Raised inside a bag's writer it left a chunk half-closed, and the run's last flush then
wrote into it again: a direct run ended with an IndexError and exit 1 instead of 130,
and rows already written would have been written twice (seen on a clean clone).  Inside
`WRITING` the signal is noted, and raised where the outermost block ends, the records
whole.  Only the main thread's blocks hold it off: the signal is raised there, and
nowhere else.
"""

import signal
import threading


class _Writing:
    """`with WRITING:` around a write that must not be cut in two (nestable)."""

    def __init__(self):
        self.depth = 0  # of the main thread's blocks
        self.pending = False

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            self.depth += 1
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if threading.current_thread() is not threading.main_thread():
            return False
        self.depth -= 1
        if self.depth == 0 and self.pending:
            self.pending = False
            if kind is None:
                raise KeyboardInterrupt
        return False


WRITING = _Writing()


def interrupt(signum, frame):
    """A signal handler: KeyboardInterrupt now, or at the end of the write under way."""
    if WRITING.depth:
        WRITING.pending = True
        return
    raise KeyboardInterrupt


def interrupt_on(*signums: int) -> None:
    """Install `interrupt` for `signums` (SIGINT, SIGTERM): from the main thread only."""
    for signum in signums:
        signal.signal(signum, interrupt)
