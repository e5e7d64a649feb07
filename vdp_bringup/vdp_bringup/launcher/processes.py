"""Supervising the processes of a run: when to stop them, their stacks when they hang, and
their memory."""

import shutil
import signal
import subprocess
import time
from pathlib import Path

from vdp_plant.teardown import STACK_DUMP_SIGNAL

from .shared_memory import kill_and_free, process_status

PEER_EXIT_GRACE_S = 15.0  # for the peers to follow a finished run out (closing the bag)
FAILED_PEER_GRACE_S = 0.5  # after a failed main process: a live peer has its status by then
RECORDER_CLOSE_GRACE_S = 3.0  # after a failed main process, for the recorder to close its bag
STOP_GRACE_S = 5.0  # after SIGINT, before SIGKILL (a stopped process is killed at once)
NATIVE_DUMP_TIMEOUT_S = 30.0


def stopped(pid):
    """Whether the process is stopped (SIGSTOP, a debugger): it cannot act on SIGINT."""
    status = process_status(pid)
    return status is not None and status[0] in ('t', 'T')


def dump_stacks(role, proc, folder):
    """Ask a live process that outlived its grace for its stacks, before it is killed:
    its Python threads' (faulthandler, into its own log) and, where py-spy is installed,
    its native ones into `folder`/ROLE.native.txt."""
    if proc.poll() is not None:
        return
    proc.send_signal(STACK_DUMP_SIGNAL)
    spy = shutil.which('py-spy')
    if spy is None:
        time.sleep(0.2)  # for the process to write its dump
        return
    native = Path(folder, f'{role}.native.txt')
    with open(native, 'w') as out:
        try:
            subprocess.run([spy, 'dump', '--native', '--pid', str(proc.pid)], stdout=out,
                           stderr=subprocess.STDOUT, timeout=NATIVE_DUMP_TIMEOUT_S, check=False)
        except subprocess.TimeoutExpired:
            out.write(f'py-spy dump did not answer within {NATIVE_DUMP_TIMEOUT_S:g} s\n')


def stop(processes, grace_s=STOP_GRACE_S, on_hang=None):
    """SIGINT every live process (nodes close cleanly on it), SIGKILL what is left, and at
    once what is stopped, with its shared memory (shared_memory.py).  `on_hang(role,
    proc)` is called before a process that did not end within `grace_s` of its SIGINT is
    killed."""
    for proc in processes.values():
        if proc.poll() is None:
            if stopped(proc.pid):
                kill_and_free(proc)
            else:
                proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for role, proc in processes.items():
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            if on_hang is not None:
                on_hang(role, proc)
            kill_and_free(proc)


def peak_rss_mb(pid):
    """The high-water mark of a live process's resident memory, from /proc."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmHWM:'):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def note_peaks(processes, peaks):
    for role, proc in processes.items():
        peaks[role] = peak_rss_mb(proc.pid) or peaks.get(role)


def supervise(processes, main_role, timeout, peaks, grace_s, interrupt=None, on_hang=None):
    """Wait for `main_role` to exit and for the others to follow; note each process's peak
    memory in `peaks`.  A process that refuses its configuration (exit 2) stops the run at
    once, and so does the recorder's end (a run without its record is worthless); a
    controller that dies leaves the plant `grace_s` to notice and record why.  A process
    that has to be stopped because it outlived its time is first given to `on_hang(role,
    proc)` (for its stacks).
    Returns the role that failed first (or 'timeout'), None if none did."""
    deadline = time.monotonic() + timeout
    culprit = None
    while (code := processes[main_role].poll()) is None:
        note_peaks(processes, peaks)
        if interrupt is not None and interrupt.is_set():
            raise KeyboardInterrupt
        # The main process is left out: one that exits between the poll above and this one
        # is followed below, its exit explained by the bag, not blamed as a peer's failure.
        failed = [role for role, proc in processes.items()
                  if role != main_role and proc.poll() not in (None, 0)]
        # A refused configuration, or a lost record: nothing worth waiting for.
        fatal = [role for role in failed
                 if role == 'recorder' or processes[role].returncode == 2]
        if fatal:
            stop(processes)
            return culprit or fatal[0]
        if failed and culprit is None:
            culprit = failed[0]
            deadline = min(deadline, time.monotonic() + grace_s)
        if time.monotonic() > deadline:
            hang(processes, main_role, on_hang)
            return culprit or 'timeout'
        time.sleep(0.02)
    if code == 2:  # it refused its configuration: the others would wait for it forever
        stop(processes)
        return main_role
    if code < 0:  # killed: no final status will come, so the others are stopped at once
        stop(processes, on_hang=on_hang)  # the recorder closes its bag on SIGINT
        return culprit or main_role
    straggler = follow_main(processes, main_role, code, peaks, on_hang)
    return culprit or straggler


def hang(processes, role, on_hang):
    """`role` outlived its time: its stacks, then every process stopped."""
    if on_hang is not None and not stopped(processes[role].pid):
        on_hang(role, processes[role])
    stop(processes, on_hang=on_hang)


def follow_main(processes, main_role, code, peaks, on_hang=None):
    """Let the others follow the main process out; returns a role that had to be stopped
    or failed, None if every one ended well.  After a failed main process the recorder
    has time to close its bag (it has the final status), any other peer little, and a
    stopped one none."""
    now = time.monotonic()
    grace = {role: PEER_EXIT_GRACE_S if code == 0 else
             RECORDER_CLOSE_GRACE_S if role == 'recorder' else FAILED_PEER_GRACE_S
             for role in processes}
    for role, proc in processes.items():
        while proc.poll() is None and time.monotonic() < now + grace[role] and \
                not stopped(proc.pid):
            note_peaks({role: proc}, peaks)
            time.sleep(0.02)
        if proc.poll() is None:
            hang(processes, role, on_hang)
            return role
    # The main process's own exit code is explained by the run status in the bag.
    return next((role for role, proc in processes.items()
                 if proc.returncode and role != main_role), None)
