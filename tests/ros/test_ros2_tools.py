"""The real ROS 2 command-line tools on the project: `ros2 launch` of the launch file,
`ros2 run` of each node, and `ros2 topic echo` and `ros2 param set` on a live run."""

import contextlib
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import psutil
import pytest

from helpers import TAG_VARIABLE, ros2_command, slowed_node, step_payloads, tagged
from skips import skip, skip_unless
from vdp_bringup.analysis.records import read_run
from vdp_bringup.controllers import BUILTIN as CONTROLLERS  # the project's own
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.domains import domain_lease
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

ROOT = Path(__file__).resolve().parents[2]
ROS2 = ros2_command(ROOT)
pytestmark = skip_unless(ROS2 is not None, 'ros2-tools')


def ros2_daemons():
    """The pids of the ros2 daemons running on this host."""
    found = subprocess.run(['pgrep', '-f', '_ros2_daemon'], capture_output=True, text=True)
    return set(found.stdout.split())


@pytest.fixture(autouse=True, scope='module')
def no_daemon_left():
    """The tools run without the daemon (--no-daemon where a verb would start one): a
    daemon would outlive the suite."""
    before = ros2_daemons()
    yield
    assert ros2_daemons() - before == set(), 'a ros2 daemon was started and left running'


@pytest.fixture
def domain():
    """A ROS domain of its own, localhost only, as `vdp run` gives each run."""
    with domain_lease() as domain_id:
        yield dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def ros2(env, *args, timeout=90):
    return subprocess.run([ROS2, *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize('controller', sorted(CONTROLLERS))
def test_ros2_launch_records_the_same_bag_as_vdp_run(controller, domain, tmp_path):
    bag, temporary = tmp_path / 'launched', tmp_path / 'tmp'
    temporary.mkdir()  # where the launch keeps its nodes' parameter files while it runs
    result = ros2(dict(domain, TMPDIR=str(temporary)), 'launch', 'vdp_bringup',
                  'vdp.launch.py', f'controller:={controller}', 'mu:=1.0', 'lam:=5.0',
                  't_end:=2.0', f'bag:={bag}')
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert 'process has finished cleanly' in result.stdout
    assert list(temporary.iterdir()) == []  # they went with it
    # vdp run's bag, on the direct backend: test_direct_backend holds it to the DDS bag of
    # every controller, message for message, and it costs no second start of the nodes.
    reference = RunConfig(bag=str(tmp_path / 'vdp-run'), controller=controller, t_end=2.0,
                          backend='direct')
    assert run(reference).ok
    assert step_payloads(bag) == step_payloads(reference.bag)


def test_ros2_launch_runs_the_loop_on_the_wall_clock(domain, tmp_path):
    bag = tmp_path / 'wall'
    result = ros2(domain, 'launch', 'vdp_bringup', 'vdp.launch.py', 'controller:=c',
                  't_end:=1.0', 'clock:=wall', 'real_time_factor:=2.0', f'bag:={bag}')
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    record = read_run(bag)
    assert record.run_info['plant']['parameters']['clock'] == 'wall'
    assert record.counts['/vdp/timing'] == 101 and len(record.timing['late']) == 101
    assert 'latency p50' in result.stdout  # the plant's summary line


# How a node's command line ends where the launch starts it: role by executable.
LAUNCHED_ROLES = {'/lib/vdp_plant/plant': 'plant', '/lib/vdp_plant/recorder': 'recorder',
                  '/lib/vdp_controllers/ff': 'controller'}


def test_ros2_launch_pins_the_loop_apart_from_its_recorder(domain, tmp_path):
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        skip('one-cpu', f'this process may run on CPU {cpus[0]} only')
    tag = f'launch-pinned-{os.getpid()}'
    seen, stop = {}, threading.Event()

    def watch():  # each node's CPUs, read from outside while the launch runs
        while not stop.wait(0.05):
            for proc, _ in tagged(tag):
                for end, role in LAUNCHED_ROLES.items():
                    if any(arg.endswith(end) for arg in proc.info['cmdline'] or []):
                        with contextlib.suppress(psutil.Error):
                            seen[role] = set(proc.cpu_affinity())
    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        result = ros2(dict(domain, **{TAG_VARIABLE: tag}), 'launch', 'vdp_bringup',
                      'vdp.launch.py', 'controller:=ff', 't_end:=3.0', 'clock:=wall',
                      f'loop_cpus:={cpus[-1]}', f'bag:={tmp_path / "pinned"}')
    finally:
        stop.set()
        watcher.join()
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    loop = {cpus[-1]}
    assert seen == {'plant': loop, 'controller': loop, 'recorder': set(cpus[:-1])}


def test_ros2_launch_refuses_the_direct_backend_naming_vdp_run(domain, tmp_path):
    result = ros2(domain, 'launch', 'vdp_bringup', 'vdp.launch.py', 'backend:=direct',
                  f'bag:={tmp_path / "b"}')
    assert result.returncode != 0
    assert 'backend: ros2 launch starts the nodes over DDS; for the direct backend use vdp ' \
        'run --backend direct' in result.stdout + result.stderr
    assert not (tmp_path / 'b').exists()


def test_ros2_run_of_each_node_gives_the_direct_loop(domain, tmp_path):
    bag = tmp_path / 'by-hand'
    nodes = [('vdp_plant', 'recorder', f'bag:={bag}'), ('vdp_controllers', 'c', 'lam:=5.0'),
             ('vdp_plant', 'plant', 't_end:=3.0')]
    procs = [subprocess.Popen([ROS2, 'run', package, executable, '--ros-args', '-p', param],
                              env=domain, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True) for package, executable, param in nodes]
    outputs = [proc.communicate(timeout=90)[0] for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0, 0], outputs
    record = read_run(bag)
    law = make_control_law('c', 5.0, 1.0, resolve_gains('cooper2017', 1.0))
    want = simulate(law, time_grid(0.01, 3.0), 1.0)
    assert len(record.t) == 301
    assert np.array_equal(record.x, want.x) and np.array_equal(record.force, want.force)


def test_topic_echo_and_param_set_on_a_live_run(tmp_path):
    """A slowed run with C on standby: `ros2 topic echo --once` prints a state, and
    `ros2 param set /plant active_controller c_controller` hands over within the run."""
    with domain_lease() as domain_id:  # held all along: the run's, which the tools join
        domain = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                      ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        # FF slowed (10 s at least) for the tools to find the run; C ends it at full speed.
        config = RunConfig(bag=str(tmp_path / 'live'), controller='ff', standby=('c',),
                           t_end=50.0, domain_id=domain_id,
                           params_files=(slowed_node(tmp_path, 'ff_controller', 0.002),))
        results = []
        runner = threading.Thread(target=lambda: results.append(run(config)))
        runner.start()
        try:
            echo = ros2(domain, 'topic', 'echo', '--no-daemon', '--once', '/vdp/state',
                        'sensor_msgs/msg/JointState', timeout=60)
            assert echo.returncode == 0, echo.stderr
            assert 'name:\n- x' in echo.stdout and 'position:' in echo.stdout
            assert 'frame_id: ff_controller' in echo.stdout
            # Without the daemon: 1 s to discover the running plant, which announces itself
            # every 0.5 s (with Fast DDS's 3 s, half the calls with the default 0.5 s of
            # discovery said 'Node not found': docs/benchmark.md).
            switched = ros2(domain, 'param', 'set', '--no-daemon', '--spin-time', '1', '--timeout',
                            '10', '/plant', 'active_controller', 'c_controller')
            assert switched.returncode == 0 and 'Set parameter successful' in switched.stdout, \
                switched.stdout + switched.stderr
        finally:
            runner.join(timeout=120)
    assert results and results[0].ok, results and results[0].summary()
    active = read_run(config.bag).active
    first_c = active.index('c_controller')
    assert set(active[:first_c]) == {'ff_controller'} and set(active[first_c:]) == {'c_controller'}
    assert 0 < first_c < len(active) - 1
