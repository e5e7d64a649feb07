"""Helpers the test modules share: a bag's raw messages, and Ctrl-C at the right moment."""

import contextlib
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


@contextlib.contextmanager
def network_hosts(subnet, names=('h1', 'h2')):
    """Two network namespaces joined by a veth pair, {name: (namespace, device, address)}
    with the addresses SUBNET.1 and SUBNET.2; their only interfaces are loopback and the
    veth, so every packet between them stays inside what this makes.  Needs root."""
    import subprocess
    tag = os.getpid() % 100000
    hosts = {name: (f'vdp{name}_{tag}', f'vdp{name}v{tag}', f'{subnet}{i + 1}')
             for i, name in enumerate(names)}

    def sh(*args):
        subprocess.run(args, check=True, capture_output=True)
    try:
        for ns, _, _ in hosts.values():
            sh('ip', 'netns', 'add', ns)
        first, second = (hosts[name][1] for name in names)
        sh('ip', 'link', 'add', first, 'type', 'veth', 'peer', 'name', second)
        for ns, dev, address in hosts.values():
            sh('ip', 'link', 'set', dev, 'netns', ns)
            sh('ip', '-n', ns, 'addr', 'add', f'{address}/24', 'dev', dev)
            sh('ip', '-n', ns, 'link', 'set', dev, 'up')
            sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')
        yield hosts
    finally:
        for ns, _, _ in hosts.values():
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)


def veth_bytes(ns, dev, direction):
    """Bytes the veth `dev` in namespace `ns` has sent ('tx') or received ('rx')."""
    import json
    import subprocess
    out = subprocess.run(['ip', '-n', ns, '-j', '-s', 'link', 'show', 'dev', dev],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)[0]['stats64'][direction]['bytes']
