"""The launcher finds the Fast DDS segments a process holds and removes them once it has
ended, and never one whose lock is still held (launcher/shared_memory.py)."""

import secrets
import subprocess
import sys

import pytest

from vdp_bringup.launcher import shared_memory

# Holds an exclusive flock on the file argv[1], as a participant holds its segment's lock
# file, until its input ends.
HOLDER = '''
import fcntl, sys
lock = open(sys.argv[1], 'ab')
fcntl.flock(lock, fcntl.LOCK_EX)
print('held', flush=True)
sys.stdin.read()
'''


@pytest.fixture
def segment():
    """A segment and its lock file, named as Fast DDS names them; removed afterwards."""
    name = f'fastrtps_{secrets.token_hex(8)}'
    data, lock = shared_memory.SHM / name, shared_memory.SHM / f'{name}_el'
    data.write_bytes(b'\0' * 64)
    lock.touch()
    yield data, lock
    data.unlink(missing_ok=True)
    lock.unlink(missing_ok=True)


def holder(lock):
    proc = subprocess.Popen([sys.executable, '-c', HOLDER, str(lock)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == 'held\n'
    return proc


def test_a_killed_holders_segment_is_found_and_removed(segment):
    data, lock = segment
    proc = holder(lock)
    assert shared_memory.held_segments(proc.pid) == [lock]
    shared_memory.kill_and_free(proc)
    assert proc.returncode == -9
    assert not data.exists() and not lock.exists()


def test_a_segment_whose_lock_is_held_is_kept(segment):
    data, lock = segment
    proc = holder(lock)
    try:
        assert shared_memory.remove_if_free([lock]) == []
        assert data.exists() and lock.exists()
    finally:
        proc.communicate('')
    assert shared_memory.remove_if_free([lock]) == [data]  # its holder has ended
    assert not data.exists() and not lock.exists()


def test_another_process_holds_none_of_them(segment):
    _, lock = segment
    proc = holder(lock)
    try:
        other = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stdin.read()'],
                                 stdin=subprocess.PIPE, text=True)
        assert shared_memory.held_segments(other.pid) == []
        other.communicate('')
    finally:
        proc.communicate('')


def test_a_killed_groups_segments_are_found_and_removed(segment):
    """A command that starts the node as a child of its own (as `ros2 run` does), killed
    with its whole group: the child's segment goes too."""
    data, lock = segment
    leader = ('import subprocess, sys\n'
              f'subprocess.run([sys.executable, "-c", {HOLDER!r}, {str(lock)!r}])')
    proc = subprocess.Popen([sys.executable, '-c', leader], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stdout.readline() == 'held\n'
    members = shared_memory.group_members(proc.pid)
    assert len(members) == 2 and proc.pid in members
    shared_memory.kill_group_and_free(proc)
    assert shared_memory.group_members(proc.pid) == []
    assert not data.exists() and not lock.exists()
