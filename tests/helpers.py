"""Helpers the test modules share: a bag's raw messages, Ctrl-C at the right moment, waiting
on a run's progress, network hosts, a run whose cluster task raises, a run with a peer
killed, and a wall-clock run's figures counted from its bag."""

import contextlib
import itertools
import os
import re
import signal
import statistics
import time
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from vdp_bringup.launcher import RunConfig


def raw_messages(bag):
    """{topic: [(time_ns, payload bytes), ...]} of a bag, in time order per topic."""
    topics = defaultdict(list)
    with Reader(bag) as reader:
        for connection, time_ns, raw in reader.messages():
            topics[connection.topic].append((time_ns, bytes(raw)))
    return dict(topics)


def run_infos(bag):
    """{node: run info} of a bag, less what names the bag and how it was started."""
    import json

    from vdp_plant.bag import deserialize
    from vdp_plant.topics import RUN_INFO
    infos = {}
    for _, raw in raw_messages(bag)[RUN_INFO]:
        info = json.loads(deserialize(raw, 'std_msgs/msg/String').data)
        if info['role'] == 'recorder':
            info.pop('bag')
            for name in ('bag', 'launch'):
                info['parameters'].pop(name)
        infos[info['node']] = info
    return infos


def assert_same_bag(direct, dds):
    """The direct bag holds the DDS bag's step messages byte for byte, the same run status
    and run infos (but for the bag's path and the recorder's launch), recorder summary and
    metadata.  (A latched string's sample ends in alignment padding between processes and
    without it inside one: its text is what is compared.)"""
    from vdp_plant.bag import bag_metadata, custom_data, deserialize
    from vdp_plant.topics import RUN_STATUS, STEP_TOPIC_TYPES
    ours, theirs = raw_messages(direct), raw_messages(dds)
    assert sorted(ours) == sorted(theirs)
    for topic in theirs:
        if topic in STEP_TOPIC_TYPES:
            assert ours[topic] == theirs[topic], f'{direct}: {topic}'
    text = lambda bag: [(t, deserialize(raw, 'std_msgs/msg/String').data)  # noqa: E731
                        for t, raw in bag[RUN_STATUS]]
    assert text(ours) == text(theirs)
    assert run_infos(direct) == run_infos(dds)
    mine, other = custom_data(direct), custom_data(dds)
    for key in ('vdp.status', 'vdp.recorder'):
        assert mine[key] == other[key], key
    assert mine['vdp.launch'] == {'backend': 'direct'} and 'vdp.launch' not in other
    ours, theirs = bag_metadata(direct), bag_metadata(dds)  # what rosbag2 reads of a bag
    for key in ('duration', 'starting_time', 'message_count', 'topics_with_message_count',
                'ros_distro', 'storage_identifier', 'version'):
        assert ours[key] == theirs[key], key


def rewritten_bag(source, target, edit_run_info):
    """A copy of the bag `source` at `target`, each run info message's JSON object passed
    through `edit_run_info(info) -> info`: a bag such as another program would record."""
    import json

    from vdp_plant.bag import TYPESTORE, BagWriter, custom_data
    from vdp_plant.topics import RUN_INFO
    writer = BagWriter(target)
    with Reader(source) as reader:
        for connection in reader.connections:
            writer.add_topic(connection.topic, connection.msgtype,
                             connection.ext.offered_qos_profiles[0])
        for connection, time_ns, raw in reader.messages():
            if connection.topic == RUN_INFO:
                message = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
                message.data = json.dumps(edit_run_info(json.loads(message.data)))
                raw = TYPESTORE.serialize_cdr(message, connection.msgtype)
            writer.write(connection.topic, time_ns, bytes(raw))
    for key, value in custom_data(source).items():
        writer.set_custom_data(key, value)
    writer.close()


def step_payloads(bag):
    """The per-step topics' payloads: what two runs of the same loop must share exactly."""
    return {topic: messages for topic, messages in raw_messages(bag).items()
            if topic not in ('/vdp/run_info', '/vdp/run_status')}


# How a command is interrupted: Ctrl-C in a terminal signals its whole process group;
# `timeout`, systemd or a batch system send SIGTERM to the command alone.
INTERRUPTIONS = {'ctrl-c': (signal.SIGINT, True), 'sigterm': (signal.SIGTERM, False)}


def interrupt_when(proc, ready, settle_s, timeout=60, how='ctrl-c'):
    """Wait until `ready()` while `proc` runs, let it run `settle_s` more, then interrupt
    it `how` INTERRUPTIONS says; returns its (stdout, stderr)."""
    deadline = time.monotonic() + timeout
    try:
        while not ready():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.1)
        time.sleep(settle_s)
        sig, whole_group = INTERRUPTIONS[how]
        if whole_group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        return proc.communicate(timeout=60)
    except BaseException:  # a failed test leaves nothing running (`proc` leads its group)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        raise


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
    import fcntl
    target = Path(root) / '.venv' / 'ros2-tools'
    target.parent.mkdir(exist_ok=True)
    with open(target.parent / 'ros2-tools.lock', 'w') as lock:  # tests side by side
        fcntl.flock(lock, fcntl.LOCK_EX)  # install once: the others wait for it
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


@contextlib.contextmanager
def listening(domain_id, topic, on_message, qos=None):
    """A subscriber of this test process to `topic` in ROS domain `domain_id` (localhost
    discovery, as a run's processes have it), calling `on_message(msg, arrival, info)` on
    a thread of its own with the steady-clock time of arrival and the sample's rmw
    message info (its source and received timestamps).  Best effort by default: a
    listener must never slow the loop's writers down."""
    import threading

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from vdp_plant.protocol import message_type
    # As a run's processes have it, for the whole block: Fast DDS reads it when it first
    # needs the participant, not at rclpy.init (a listener whose variable was restored
    # at once was seen to discover nobody).  A run started in the block inherits it: the
    # launcher's own setting is checked where no listener is (test_wall_clock.py).
    saved = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = Context()
    rclpy.init(context=context, domain_id=int(domain_id))
    node = rclpy.create_node(f"test_listener_{topic.strip('/').replace('/', '_')}",
                             context=context)
    node.create_subscription(
        message_type(topic), topic,
        lambda msg, info: on_message(msg, time.monotonic(), info),
        qos or QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        yield node
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        spinner.join(5)
        if saved is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE')
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = saved


@contextlib.contextmanager
def recorder_progress(domain_id):
    """A function giving the stamp (ns) of the last state that the recorder of the run in
    ROS domain `domain_id` says it holds (its heartbeat), -1 before the first: a test waits
    on it instead of sleeping a time that assumes the loop's rate."""
    from vdp_plant.protocol import PROGRESS_QOS
    from vdp_plant.topics import RECORDER_PROGRESS
    latest = {'ns': -1}

    def on_progress(msg, *_):
        latest['ns'] = max(latest['ns'], msg.clock.sec * 10**9 + msg.clock.nanosec)
    with listening(domain_id, RECORDER_PROGRESS, on_progress, PROGRESS_QOS):
        yield lambda: latest['ns']


@dataclass(frozen=True)
class Arrival:
    """When a sample reached this process (`at`, steady clock, s), and its rmw timestamps
    (s, the system clock): `sent` when the publisher wrote it, `received` when this
    process's DDS took it in, before any Python of the listener's ran."""
    at: float
    sent: float
    received: float


@contextlib.contextmanager
def state_arrivals(domain_id):
    """{state stamp (ns): Arrival} of the run in ROS domain `domain_id`, filled as the
    plant publishes: the pace seen from outside."""
    from vdp_plant.topics import STATE
    arrivals = {}

    def on_state(msg, at, info):
        arrivals.setdefault(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                            Arrival(at, info['source_timestamp'] * 1e-9,
                                    info['received_timestamp'] * 1e-9))
    with listening(domain_id, STATE, on_state):
        yield arrivals


def free_domain():
    """A ROS domain id free now, for a run in another process that the test must reach
    (a run in this one is given a lease the test holds: `with domain_lease() as lease:
    RunConfig(domain_id=lease)`, with no moment in which another run could take it)."""
    from vdp_bringup.launcher.domains import domain_lease
    with domain_lease() as domain_id:
        return int(domain_id)


def interrupted_vdp_run(vdp, bag, args=(), how='ctrl-c', env=None):
    """`vdp run ARGS --bag BAG`, interrupted `how` once its recorder holds 1 s of states
    (an interrupt before step 0 removes the bag, by design); (the process, its stdout, its
    stderr)."""
    import subprocess
    domain = free_domain()
    with recorder_progress(domain) as recorded:
        proc = subprocess.Popen([vdp, 'run', *args, '--domain-id', str(domain), '--bag',
                                 str(bag)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=env, start_new_session=True)
        out, err = interrupt_when(proc, lambda: recorded() > 10**9, settle_s=0.5, how=how)
    return proc, out, err


def bar_count(proc):
    """Read `proc`'s stderr as it comes, in a thread; returns a function giving the largest
    count its progress has shown ('DPC mu=1 L=5: 200/1000 iterations, ...' where stderr is
    not a terminal), 0 before the first, and one giving all the text read so far."""
    import re
    import threading
    text = []

    def read():
        for chunk in iter(lambda: proc.stderr.read(64), ''):
            text.append(chunk)
    threading.Thread(target=read, daemon=True).start()

    def count():
        counts = re.findall(r': (\d+)/\d+ ', ''.join(text))
        return max(map(int, counts), default=0)
    return count, lambda: ''.join(text)


def wait_for(condition, timeout, proc=None):
    """Wait until `condition()` (while `proc` runs, if given); fail after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'the condition did not come'
        assert proc is None or proc.poll() is None, 'the process ended first'
        time.sleep(0.05)


@dataclass
class RaisingConfig(RunConfig):
    """A run whose task raises on a cluster worker (not a run that fails: that returns its
    result), counting its attempts in the file `attempts`."""
    attempts: str = ''

    def validated(self):
        with open(self.attempts, 'a') as stream:
            stream.write('attempt\n')
        raise RuntimeError('this worker cannot start the run')


@dataclass
class CountingConfig(RunConfig):
    """A run as it is, counting its attempts in the file `attempts` where it runs."""
    attempts: str = ''

    def validated(self):
        with open(self.attempts, 'a') as stream:
            stream.write('attempt\n')
        return super().validated()


TAG_VARIABLE = 'VDP_TEST_TAG'


def tagged(tag):
    """(psutil process, its environment) of each live process whose environment holds
    TAG_VARIABLE=tag: those a test started and every process they started in turn (each
    inherits the environment); `info` has its pid, cmdline and create_time."""
    import psutil
    for proc in psutil.process_iter(['pid', 'cmdline', 'environ', 'create_time', 'status']):
        environment = proc.info['environ'] or {}  # None: gone, or not ours to read
        if environment.get(TAG_VARIABLE) == tag and proc.info['status'] != psutil.STATUS_ZOMBIE:
            yield proc, environment


def tagged_processes(tag):
    """'pid command' of the live processes tagged `tag` (see `tagged`)."""
    return [f"{proc.pid} {' '.join(proc.info['cmdline'] or [])}" for proc, _ in tagged(tag)]


# A workspace of the user's on top of the project's (plugins): shells with the project's
# environment and the overlays sourced, as a user's shell has them.
ROOT = __import__('pathlib').Path(__file__).resolve().parents[1]
ENV = ROOT / 'scripts' / 'env.sh'


def sourced(command, overlays=()):
    """A bash command line: the project's environment and each overlay sourced, then
    `command`."""
    import shlex
    return ' && '.join([f'source {shlex.quote(str(ENV))}'] + [
        f'source {shlex.quote(str(o / "install" / "setup.bash"))}' for o in overlays]
        + [command])


def shell(command, overlays=(), timeout=300):
    import subprocess
    return subprocess.run(['bash', '-c', sourced(command, overlays)], capture_output=True,
                          text=True, timeout=timeout)


def build_overlay(workspace):
    """colcon build of the packages under workspace/src, on top of the project."""
    import shlex
    done = shell(f'cd {shlex.quote(str(workspace))} && colcon --log-base log build '
                 '--base-paths src --event-handlers console_direct-')
    assert done.returncode == 0, done.stdout + done.stderr


@contextlib.contextmanager
def local_cluster(log_folder, overlays=()):
    """A Dask scheduler and one worker on localhost, started in shells with `overlays`
    sourced (the workers import the plugins); yields the scheduler's address once the
    worker has joined."""
    import socket
    import subprocess
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    address = f'tcp://127.0.0.1:{port}'
    processes = []
    try:
        for name, command in (('scheduler', f'dask scheduler --host 127.0.0.1 --port {port} '
                               '--no-dashboard'),
                              ('worker', f'dask worker {address} --nthreads 1 --no-dashboard')):
            with open(log_folder / f'{name}.log', 'w') as log:
                processes.append(subprocess.Popen(
                    ['bash', '-c', sourced(f'exec {command}', overlays)], stdout=log,
                    stderr=subprocess.STDOUT, start_new_session=True))
        from distributed import Client
        with Client(address, timeout=60) as client:  # the worker has joined
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for proc in processes:
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in processes:
            proc.wait(30)


def scaffolded_overlay(workspace, verb, name):
    """A workspace outside the repository with the package `vdp VERB NAME` writes, built."""
    made = shell(f'vdp {verb} {name} --out {workspace / "src"}')
    assert made.returncode == 0, made.stderr
    build_overlay(workspace)
    return workspace


def assert_switches_to_and_back(overlay, bag, name, node):
    """A run of C that switches to the controller `name` (node `node`) at 1 s and back at
    2 s answers each step by the node that was active."""
    from vdp_bringup.analysis.records import read_run
    done = shell(f'vdp run --controller c --switch-at 1:{name} --switch-at 2:c --t-end 3 '
                 f'--bag {bag}', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    frames = read_run(bag).active
    assert [frames[0], frames[150], frames[250]] == ['c_controller', node, 'c_controller']


def slowed_node(folder, node, step_delay):
    """A parameter file that slows the controller `node` alone (each answer `step_delay` s
    late): a run that must outlast a switch from it, and then ends at full speed."""
    import yaml
    path = Path(folder, f'slowed_{node}.yaml')
    path.write_text(yaml.safe_dump({f'/{node}': {'ros__parameters': {
        'step_delay': float(step_delay)}}}))
    return str(path)


def held_domains(pid):
    """The ROS domains whose lock files process `pid` holds open (none once it is gone)."""
    found = set()
    with contextlib.suppress(OSError):
        for fd in Path(f'/proc/{pid}/fd').iterdir():
            with contextlib.suppress(OSError):
                target = os.readlink(fd)
                if Path(target).parent.name == 'vdp-ros-domains':
                    found.add(int(Path(target).stem))
    return found


def ended(pid):
    """Whether process `pid` has ended (gone, or a zombie its parent has yet to reap)."""
    import psutil
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def native_executable(name):
    """An executable of vdp_native, as colcon installed it; the test is skipped with the
    declared key where the package is not built (no C compiler or cmake)."""
    from skips import skip
    from vdp_bringup.launcher.executables import executable
    from vdp_plant.errors import RunError
    try:
        return executable('vdp_native', name)
    except RunError:
        skip('native')


# The figures of a wall-clock run's summary (vdp_plant.timing) that tests count again.
SUMMARY_KEYS = ('timed_steps', 'late_steps', 'late_share', 'longest_late_run', 'unanswered',
                'latency_p50_s', 'latency_p99_s', 'latency_max_s', 'tick_lag_p99_s', 'pace')


def summary_from_the_recorded_steps(timing, tick_s):
    """The run's figures counted here from the per-step values its bag records (not by
    vdp_plant.timing): what the plant's and the analysis's summaries must both say."""
    late = timing['late'][1:].astype(bool)  # t_0's message is a placeholder
    latency = timing['latency_s'][1:]
    arrived = sorted(latency[~np.isnan(latency)])
    runs = [len(list(group)) for flag, group in itertools.groupby(late) if flag]
    scheduled = len(late) * tick_s
    return {'timed_steps': len(late), 'late_steps': int(np.count_nonzero(late)),
            'late_share': np.count_nonzero(late) / len(late),
            'longest_late_run': max(runs, default=0), 'unanswered': len(latency) - len(arrived),
            'latency_p50_s': statistics.median(arrived),
            'latency_p99_s': statistics.quantiles(arrived, n=100, method='inclusive')[98],
            'latency_max_s': arrived[-1],
            'tick_lag_p99_s': statistics.quantiles(timing['tick_lag_s'][1:], n=100,
                                                   method='inclusive')[98],
            'pace': scheduled / (scheduled + max(timing['tick_lag_s'][-1], 0.0))}


def shared_memory_segments(pid):
    """The Fast DDS shared-memory segments process `pid` has open: each participant keeps
    its lock file (/dev/shm/fastrtps_<16 hex>_el) open as long as it lives."""
    found = []
    for fd in Path(f'/proc/{pid}/fd').iterdir():
        with contextlib.suppress(OSError):
            target = os.readlink(fd)
            if re.fullmatch(r'/dev/shm/fastrtps_[0-9a-f]{16}_el', target):
                found.append(target[:-len('_el')])
    return found


def run_and_kill(config, role, after_states=300, sig=signal.SIGKILL, segments=None):
    """Run `config`, send `sig` to the `role` process once the recorder says it holds
    `after_states` states of 10 ms; returns (result, seconds from the signal to the end of
    the run, the pids).  `segments`, a list, gets that process's shared-memory segments,
    as they were just before the signal; a SIGKILLed process's are removed after the run
    (a crash leaves them, docs/faults.md: the suite must not fill /dev/shm)."""
    import threading

    from vdp_bringup.launcher import run
    from vdp_bringup.launcher.domains import domain_lease
    from vdp_bringup.launcher.shared_memory import remove_if_free
    pids, killed, held = {}, {}, []

    def killer(recorded):
        deadline = time.monotonic() + 60
        while recorded() < after_states * 10_000_000 and time.monotonic() < deadline:
            time.sleep(0.01)
        held.extend(shared_memory_segments(pids[role]))
        if segments is not None:
            segments.extend(held)
        os.kill(pids[role], sig)
        killed['at'] = time.monotonic()
    with domain_lease() as domain, recorder_progress(domain) as recorded:
        config = replace(config, domain_id=domain)
        thread = threading.Thread(target=killer, args=(recorded,))
        thread.start()
        result = run(config, on_start=pids.update)
        thread.join()
    if sig == signal.SIGKILL:
        remove_if_free([Path(f'{segment}_el') for segment in held])
    return result, time.monotonic() - killed['at'], pids


def assert_gone(pids):
    """No process of the run is left."""
    for pid in pids.values():
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, 0)
            raise AssertionError(f'process {pid} is still there')


def taskset_ranges(cpus):
    """CPUs as `taskset -c` lists them in ranges ('0-1,3'): what the run's refusals of
    loop_cpus name, written here apart from vdp_bringup.cpus."""
    groups = itertools.groupby(enumerate(sorted(cpus)), lambda pair: pair[1] - pair[0])
    spans = [[cpu for _, cpu in group] for _, group in groups]
    return ','.join(str(s[0]) if len(s) == 1 else f'{s[0]}-{s[-1]}' for s in spans)
