"""A CPU load beside a run, for timing studies: busy processes the launcher starts before
the run's nodes and kills after them."""

import subprocess
import sys
from contextlib import contextmanager

BUSY_LOOP = 'while True: pass'


@contextmanager
def busy_processes(count: int):
    """`count` processes that each keep one core busy, for the duration of the block."""
    procs = [subprocess.Popen([sys.executable, '-c', BUSY_LOOP], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True) for _ in range(count)]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait()
