"""A ROS domain of its own for each run on a host, held with a lock file."""

import fcntl
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from vdp_plant.errors import ParameterError, RunError

DOMAIN_IDS = range(1, 101)  # a safe range for Fast DDS's port arithmetic on one host


@contextmanager
def domain_lease(domain_id=None):
    """A ROS domain id no other run on this host holds, held until the block ends."""
    folder = Path(tempfile.gettempdir(), 'vdp-ros-domains')
    folder.mkdir(exist_ok=True)
    candidates = [domain_id] if domain_id is not None else \
        sorted(DOMAIN_IDS, key=lambda d: (d - os.getpid()) % len(DOMAIN_IDS))
    for candidate in candidates:
        lock = open(folder / f'{candidate}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        try:
            yield candidate
        finally:
            lock.close()
        return
    if domain_id is not None:
        raise ParameterError(f'domain_id: {domain_id} is held by another run on this host')
    raise RunError(f'every ROS domain id in {candidates[0]}..{candidates[-1]} is in use')
