"""A ROS domain of its own for each run on a host, held with a lock file."""

import fcntl
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from vdp_plant.errors import ParameterError, RunError

DOMAIN_IDS = range(1, 101)  # a safe range for Fast DDS's port arithmetic on one host


class Lease(int):
    """A ROS domain id, with the descriptor of the lock that holds it: a process started
    with it (`pass_fds=(lease.lock_fd,)`) holds the domain too, for as long as it lives,
    so that a run whose launcher died keeps its domain until its processes end."""

    lock_fd: int


@contextmanager
def domain_lease(domain_id=None):
    """A ROS domain id (a Lease) no other run on this host holds, held until the block
    ends and any process given its lock has ended.  A Lease given by its holder (a test
    that must know the run's domain beforehand) is used as it is: taking it again would
    leave a moment in which another run could take it."""
    if isinstance(domain_id, Lease):
        yield domain_id
        return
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
        lease = Lease(candidate)
        lease.lock_fd = lock.fileno()
        try:
            yield lease
        finally:
            lock.close()
        return
    if domain_id is not None:
        raise ParameterError(f'domain_id: {domain_id} is held by another run on this host')
    raise RunError(f'every ROS domain id in {DOMAIN_IDS[0]}..{DOMAIN_IDS[-1]} is in use')
