"""Supervising the processes of a run: when to stop them, and their memory."""

import signal
import subprocess
import time
from pathlib import Path

PEER_EXIT_GRACE_S = 15.0  # for the peers to follow a finished run out (closing the bag)
FAILED_PEER_GRACE_S = 0.5  # after a failed main process: a live peer has its status by then
RECORDER_CLOSE_GRACE_S = 3.0  # after a failed main process, for the recorder to close its bag
STOP_GRACE_S = 5.0  # after SIGINT, before SIGKILL (a stopped process is killed at once)


def stopped(pid):
    """Whether the process is stopped (SIGSTOP, a debugger): it cannot act on SIGINT."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] in 'tT'
    except (OSError, IndexError):
        return False


def stop(processes, grace_s=STOP_GRACE_S):
    """SIGINT every live process (nodes close cleanly on it), SIGKILL what is left, and at
    once what is stopped."""
    for proc in processes.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL if stopped(proc.pid) else signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in processes.values():
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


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


def supervise(processes, main_role, timeout, peaks, grace_s, interrupt=None):
    """Wait for `main_role` to exit and for the others to follow; note each process's peak
    memory in `peaks`.  A process that refuses its configuration (exit 2) stops the run at
    once, and so does the recorder's end (a run without its record is worthless); a
    controller that dies leaves the plant `grace_s` to notice and record why.
    Returns the role that failed first (or 'timeout'), None if none did."""
    deadline = time.monotonic() + timeout
    culprit = None
    while (code := processes[main_role].poll()) is None:
        note_peaks(processes, peaks)
        if interrupt is not None and interrupt.is_set():
            raise KeyboardInterrupt
        failed = [role for role, proc in processes.items() if proc.poll() not in (None, 0)]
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
            stop(processes)
            return culprit or 'timeout'
        time.sleep(0.02)
    if code == 2:  # it refused its configuration: the others would wait for it forever
        stop(processes)
        return main_role
    if code < 0:
        culprit = culprit or main_role  # killed: the others learn nothing from it
    straggler = follow_main(processes, main_role, code, peaks)
    return culprit or straggler


def follow_main(processes, main_role, code, peaks):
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
            stop(processes)
            return role
    # The main process's own exit code is explained by the run status in the bag.
    return next((role for role, proc in processes.items()
                 if proc.returncode and role != main_role), None)
