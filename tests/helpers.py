"""Helpers the test modules share: a bag's raw messages, and Ctrl-C at the right moment."""

import os
import signal
import time
from collections import defaultdict

from rosbags.rosbag2 import Reader


def raw_messages(bag):
    """{topic: [(time_ns, payload bytes), ...]} of a bag, in time order per topic."""
    topics = defaultdict(list)
    with Reader(bag) as reader:
        for connection, time_ns, raw in reader.messages():
            topics[connection.topic].append((time_ns, bytes(raw)))
    return dict(topics)


def step_payloads(bag):
    """The per-step topics' payloads: what two runs of the same loop must share exactly."""
    return {topic: messages for topic, messages in raw_messages(bag).items()
            if topic not in ('/vdp/run_info', '/vdp/run_status')}


def interrupt_when(proc, ready, settle_s, timeout=60):
    """Wait until `ready()` while `proc` runs, let it run `settle_s` more, then Ctrl-C its
    process group (as a terminal would); returns its (stdout, stderr)."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    time.sleep(settle_s)
    os.killpg(proc.pid, signal.SIGINT)
    return proc.communicate(timeout=60)


def ros2_command(root):
    """The real `ros2` command: on PATH (a full ROS 2 install), or the jazzy tools that the
    project's test set-up installs once from ../shared/ros2-tools into .venv/ros2-tools.
    None where neither is there (a user's clone has no ../shared)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path
    on_path = shutil.which('ros2')
    if on_path:
        return on_path
    sources = Path(root).parent / 'shared' / 'ros2-tools'
    if not (sources / 'install').exists():
        return None
    target = Path(root) / '.venv' / 'ros2-tools'
    subprocess.run(['bash', str(sources / 'install'), sys.executable, str(target)],
                   check=True, capture_output=True, timeout=600)
    return str(target / 'ros2')
