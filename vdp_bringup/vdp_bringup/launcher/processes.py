"""Supervising the processes of a run: when to stop them, and their memory."""

import signal
import subprocess
import time
from pathlib import Path

PEER_EXIT_GRACE_S = 15.0  # for the other processes to follow the main one out


def stop(processes, grace_s=5.0):
    """SIGINT every live process (nodes close cleanly on it), SIGKILL what is left."""
    for proc in processes.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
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


def supervise(processes, main_role, timeout, peaks, grace_s, interrupt=None):
    """Wait for `main_role` to exit and for the others to follow; note each process's peak
    memory in `peaks`.  A process that refuses its configuration (exit 2) stops the run at
    once, and so does the recorder's death (a run without its record is worthless); a
    controller that dies leaves the plant `grace_s` to notice and record why.
    Returns the role that failed first (or 'timeout'), None if none did."""
    deadline = time.monotonic() + timeout
    culprit = None
    while True:
        now = time.monotonic()
        for role, proc in processes.items():
            peaks[role] = peak_rss_mb(proc.pid) or peaks.get(role)
        if interrupt is not None and interrupt.is_set():
            raise KeyboardInterrupt
        code = processes[main_role].poll()
        if code == 2:  # it refused its configuration: the others would wait for it forever
            stop(processes)
            return main_role
        if code is not None:  # the run ended (well or not) and was announced to the others
            break
        if culprit is None:
            failed = [role for role, proc in processes.items() if proc.poll() not in (None, 0)]
            if failed:
                culprit = failed[0]
                # A refused configuration, or a lost record: nothing worth waiting for.
                if processes[culprit].returncode == 2 or culprit == 'recorder':
                    stop(processes)
                    return culprit
                deadline = min(deadline, now + grace_s)
        if now > deadline:
            stop(processes)
            return culprit or 'timeout'
        time.sleep(0.02)
    deadline = time.monotonic() + PEER_EXIT_GRACE_S
    for role, proc in processes.items():
        while proc.poll() is None and time.monotonic() < deadline:
            peaks[role] = peak_rss_mb(proc.pid) or peaks.get(role)
            time.sleep(0.02)
        if proc.poll() is None:
            stop(processes)
            return culprit or role
    if culprit is None:
        # The main process's own exit code is explained by the run status in the bag.
        culprit = next((role for role, proc in processes.items()
                        if proc.returncode and role != main_role), None)
    return culprit
