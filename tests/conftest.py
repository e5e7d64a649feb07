"""Shared helpers.  The suite runs against the installed workspace (scripts/test sources
ros_ws/install/setup.bash), so the nodes under test are the ones `ros2 run` starts."""

import os
import signal
import time
from collections import defaultdict

import pytest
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


@pytest.fixture
def bag_path(tmp_path):
    return lambda name='bag': str(tmp_path / name)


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
