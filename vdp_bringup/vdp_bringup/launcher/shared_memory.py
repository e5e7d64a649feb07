"""The Fast DDS shared-memory segments of a process the launcher kills.

Each participant keeps its samples in a segment of its own, /dev/shm/fastrtps_<16 hex>
(about 0.5 MB of memory), beside a lock file, `<segment>_el`, which it holds (flock) as
long as it lives.  A participant that ends closes and removes both; one that is killed
leaves them for good, so a sweep whose hung runs are killed would fill /dev/shm.  What a
process holds is read from /proc/locks before it is killed, and removed once it has
ended, where its lock is free: the names are random, so nothing of another process is
touched, and no segment is removed while someone holds its lock.  (`fastdds shm clean`
removes every unlocked one instead, which would race with a participant just starting.)
"""

import fcntl
import os
import re
import signal
import time
from pathlib import Path

SHM = Path('/dev/shm')
SEGMENT_LOCK = re.compile(r'^fastrtps_[0-9a-f]{16}_el$')
LOCK_LINE = re.compile(r'^\d+:\s+FLOCK\s+\S+\s+\S+\s+(\d+)\s+[0-9a-f]+:[0-9a-f]+:(\d+)\s')
GROUP_END_S = 5.0  # how long the members of a killed group may take to end


def held_segments(*pids: int) -> list[Path]:
    """The lock files of the segments that the live processes `pids` hold."""
    try:
        lines = Path('/proc/locks').read_text().splitlines()
        names = [name for name in os.listdir(SHM) if SEGMENT_LOCK.match(name)]
    except OSError:
        return []
    inodes = {int(found[2]) for found in map(LOCK_LINE.match, lines)
              if found and int(found[1]) in pids}
    if not inodes:
        return []
    held = []
    for name in names:
        try:
            if os.stat(SHM / name).st_ino in inodes:
                held.append(SHM / name)
        except OSError:  # removed meanwhile
            pass
    return held


def remove_if_free(lock_files: list[Path]) -> list[Path]:
    """Remove each segment and its lock file where no process holds the lock any more;
    the segments removed."""
    removed = []
    for lock_file in lock_files:
        try:
            with open(lock_file, 'rb') as lock:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # fails while held
                segment = lock_file.with_name(lock_file.name[:-len('_el')])
                segment.unlink(missing_ok=True)
                lock_file.unlink(missing_ok=True)
                removed.append(segment)
        except OSError:  # held, or gone already
            pass
    return removed


def kill_and_free(proc) -> None:
    """SIGKILL the subprocess `proc` (a Popen), wait for it, and remove the segments it
    held."""
    segments = held_segments(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    remove_if_free(segments)


def process_status(pid: int) -> tuple[str, int] | None:
    """(state, process group) of the live or zombie process `pid` (/proc), or None."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    state, _, group = stat.rsplit(')', 1)[1].split()[:3]  # after the name, which may hold ')'
    return state, int(group)


def group_members(group: int) -> list[int]:
    """The processes of process group `group` that have not ended (zombies have: their
    files, and so their locks, are closed)."""
    statuses = {int(entry): process_status(int(entry)) for entry in os.listdir('/proc')
                if entry.isdigit()}
    return [pid for pid, status in statuses.items()
            if status is not None and status[1] == group and status[0] != 'Z']


def kill_group_and_free(proc) -> None:
    """SIGKILL the process group that the subprocess `proc` leads (a command that starts
    its node as a child of its own, as `ros2 run` does), wait for its members to end, and
    remove the segments they held.  A member that outlives GROUP_END_S keeps its own."""
    segments = held_segments(*group_members(proc.pid))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + GROUP_END_S
    while group_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    remove_if_free(segments)
