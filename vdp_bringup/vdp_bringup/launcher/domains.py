"""A ROS domain of its own for each run on a host, held with a lock file."""

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

from vdp_plant.errors import ParameterError, RunError

DOMAIN_IDS = range(1, 101)  # a safe range for Fast DDS's port arithmetic on one host
# The host's leases, in one folder whatever a process's TMPDIR: two cluster jobs on one
# host, each with a TMPDIR of its own (as batch schedulers give them), must not both take
# a domain.  Open to every user (sticky, as /tmp): one user's runs must see another's.
LEASES = Path('/tmp/vdp-ros-domains')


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
    folder = lease_folder()
    candidates = [domain_id] if domain_id is not None else \
        sorted(DOMAIN_IDS, key=lambda d: (d - os.getpid()) % len(DOMAIN_IDS))
    for candidate in candidates:
        # Read-only: a lock file another user made is locked all the same.
        lock_fd = os.open(folder / f'{candidate}.lock', os.O_RDONLY | os.O_CREAT, 0o644)
        try:
            fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(lock_fd)
            continue
        lease = Lease(candidate)
        lease.lock_fd = lock_fd
        try:
            yield lease
        finally:
            os.close(lock_fd)
        return
    if domain_id is not None:
        raise ParameterError(f'domain_id: {domain_id} is held by another run on this host')
    raise RunError(f'every ROS domain id in {DOMAIN_IDS[0]}..{DOMAIN_IDS[-1]} is in use')


def lease_folder() -> Path:
    """LEASES, open to every user: made so (mkdir's mode is cut by the umask), or opened up
    by its owner (an older version made it for its user alone)."""
    try:
        LEASES.mkdir(mode=0o1777)
    except FileExistsError:
        found = LEASES.stat()
        if found.st_uid != os.getuid() or found.st_mode & 0o1777 == 0o1777:
            return LEASES
    os.chmod(LEASES, 0o1777)
    return LEASES
