"""A process's own output into a log, for a graph that runs inside it."""

import os
import sys
from contextlib import contextmanager


@contextmanager
def output_to(path):
    """The process's stdout and stderr (rcutils logs to fd 2) into `path`, for a while."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, 'w') as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
