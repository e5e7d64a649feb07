"""Whole runs over DDS: plant, controller and recorder as separate processes (or composed),
checked against the same closed loop computed directly with the pure functions."""

import threading
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from helpers import step_payloads
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


def direct(config):
    gains = resolve_gains(config.gains, config.mu) if config.controller != 'ff' else None
    law = make_control_law(config.controller, config.lam, config.mu, gains)
    return simulate(law, time_grid(config.dt, config.t_end), config.mu, *config.x0,
                    integrator=config.integrator)


def check_run_equals_direct(config):
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    grid = time_grid(config.dt, config.t_end)
    n = grid.n_steps + 1
    assert result.steps == n
    assert record.counts['/vdp/state'] == record.counts['/vdp/command'] == n
    assert record.counts['/vdp/desired'] == record.counts['/clock'] == n
    assert np.array_equal(record.t, np.array([grid.t(k) for k in range(n)]))
    want = direct(config)
    for name in ('x', 'v', 'force'):  # bit for bit: the same float operations in both
        assert np.array_equal(getattr(record, name), np.array(getattr(want, name))), name
    assert np.allclose(record.xd, config.lam * np.sin(record.t), atol=1e-12)
    assert record.status['state'] == 'finished'
    assert record.run_info['controller']['controller'] == config.controller
    assert record.run_info['plant']['parameters']['mu'] == config.mu
    if config.controller != 'ff':
        gains = resolve_gains(config.gains, config.mu)
        assert record.run_info['controller']['resolved_gains'] == {'kp': gains.kp, 'kd': gains.kd}
    return record


@pytest.mark.parametrize('controller', ['ff', 'fb', 'c'])
def test_paper_benchmark_case_over_dds_equals_the_direct_loop(bag_path, controller):
    check_run_equals_direct(RunConfig(bag=bag_path(), controller=controller, mu=1.0, lam=5.0))


def test_adaptive_integrator_and_other_case(bag_path):
    check_run_equals_direct(RunConfig(bag=bag_path(), controller='c', mu=3.0, lam=2.0, t_end=5.0,
                                      integrator='dopri5', x0=(0.5, -1.0), gains='lqr'))


# The plant's startup timeout counts from its own start: separate processes get time for
# the controller's to start too (on a loaded machine it took over 1 s once, and the
# recorder then still waited for its messages as well), composed nodes are made together.
@pytest.mark.parametrize('composed, startup_timeout', [(False, 6), (True, 1)],
                         ids=['separate', 'composed'])
def test_a_run_that_never_starts_says_what_the_recorder_waited_for(bag_path, composed,
                                                                   startup_timeout):
    """The plant can only say that the recorder never announced itself; the recorder's own
    line says why (here it waits for the run info of an observer nobody starts)."""
    config = RunConfig(bag=bag_path(), controller='ff', t_end=1.0, composed=composed, params={
        'recorder': {'require_info': ['plant', 'controller', 'observer']},
        'plant': {'startup_timeout': float(startup_timeout)}})
    result = run(config)
    assert result.status == 'failed'
    assert result.reason.endswith(f'no peers after {startup_timeout} s: missing recorder (no '
                                  'run info); the run never started; the recorder waited for '
                                  'the run info of the observer'), result.reason
    assert not Path(config.bag).exists()


def test_a_recorder_stopped_before_step_0_says_what_it_waited_for(tmp_path):
    """Ctrl-C before any peer came: the context is shut down when the recorder closes, so it
    says what it last found missing (no graph query), removes its bag and exits 130."""
    import os
    import signal
    import subprocess

    from ament_index_python.packages import get_package_prefix

    from helpers import recorder_progress, wait_for
    from vdp_bringup.launcher.domains import domain_lease
    exe = Path(get_package_prefix('vdp_plant'), 'lib', 'vdp_plant', 'recorder')
    bag = tmp_path / 'bag'
    with domain_lease() as domain, recorder_progress(domain) as progress:
        recorder = subprocess.Popen(
            [str(exe), '--ros-args', '-p', f'bag:={bag}'], stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True,
            env={**os.environ, 'ROS_DOMAIN_ID': str(domain),
                 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
        wait_for(lambda: progress() >= 0, 30, recorder)  # its heartbeat: it spins
        recorder.send_signal(signal.SIGINT)
        output = recorder.communicate(timeout=30)[0]
    assert recorder.returncode == 130, output
    assert 'the run never started; the recorder waited for step 0 of /clock, step 0 of ' \
        '/vdp/state, step 0 of /vdp/command, step 0 of /vdp/desired, the run info of the ' \
        f'plant, the run info of the controller; removed {bag}' in output, output
    assert not bag.exists()


def test_composed_mode_gives_the_same_bag_as_separate_processes(bag_path):
    separate = RunConfig(bag=bag_path('separate'), controller='c', t_end=10.0)
    composed = RunConfig(bag=bag_path('composed'), controller='c', t_end=10.0, composed=True)
    assert run(separate).ok and run(composed).ok
    assert step_payloads(separate.bag) == step_payloads(composed.bag)


def chunk_compressions(bag):
    (mcap_file,) = Path(bag).glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        return {chunk.compression for chunk in make_reader(stream).get_summary().chunk_indexes}


def test_every_compression_records_the_same_messages(bag_path):
    """zstd (the default, here with separate processes), lz4 and none (composed) bags hold
    the same payloads; the analysis reads each, and the zstd one equals the direct loop."""
    default = RunConfig(bag=bag_path('zstd'), controller='c', t_end=30.0)
    check_run_equals_direct(default)
    assert chunk_compressions(default.bag) == {'zstd'}
    for compression, codec in (('lz4', 'lz4'), ('none', '')):
        config = RunConfig(bag=bag_path(compression), controller='c', t_end=30.0,
                           composed=True, compression=compression)
        assert run(config).ok
        assert chunk_compressions(config.bag) == {codec}
        assert step_payloads(config.bag) == step_payloads(default.bag)
        assert np.array_equal(read_run(config.bag).x, read_run(default.bag).x)


def test_concurrent_runs_in_their_own_domains_match_runs_alone(bag_path):
    configs = [RunConfig(bag=bag_path('a'), controller='ff', mu=1.0, t_end=10.0),
               RunConfig(bag=bag_path('b'), controller='fb', mu=2.0, t_end=10.0)]
    results = [None, None]
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(configs[i])))
               for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert all(r.ok for r in results), [r.summary() for r in results]
    for i, config in enumerate(configs):
        # Alone: on the direct backend, whose bag test_direct_backend holds to DDS's.
        alone = RunConfig(**{**config.__dict__, 'bag': bag_path(f'alone{i}'),
                             'backend': 'direct'})
        assert run(alone).ok
        assert step_payloads(config.bag) == step_payloads(alone.bag)


TAMPERING_CONTROLLER = '''
"""FF that, after each regular answer, sends the same step's command again with another
force and the previous step's command with a wild one."""
import sys

from geometry_msgs.msg import WrenchStamped

from vdp_controllers.ff_node import FeedforwardController
from vdp_plant.protocol import run_nodes, stamp_from_ns
from vdp_plant.topics import stamp_ns


class Tampering(FeedforwardController):
    def on_state(self, msg):
        super().on_state(msg)
        ns = stamp_ns(msg.header.stamp)
        for stamp, force in ((ns, self.command_msg.wrench.force.x + 100.0),
                             (ns - 10_000_000, -1000.0)):
            if stamp >= 0:
                extra = WrenchStamped()
                stamp_from_ns(stamp, extra.header.stamp)
                extra.wrench.force.x = force
                self.command_pub.publish(extra)


sys.exit(run_nodes([Tampering], sys.argv))
'''


def test_resent_and_stale_commands_are_neither_applied_nor_recorded(tmp_path):
    """At the protocol level, over DDS: a controller that sends every step's command twice
    (the second with another force) and the previous step's once more.  The plant applies
    only the first command for t_k, the recorder records it once: the bag is the direct
    loop, bit for bit."""
    import subprocess
    import sys

    from ament_index_python.packages import get_package_prefix

    from vdp_bringup.launcher.domains import domain_lease
    from vdp_bringup.launcher.start import run_environment
    script = tmp_path / 'tampering.py'
    script.write_text(TAMPERING_CONTROLLER)
    bag = tmp_path / 'bag'

    def node(package, name):
        return str(Path(get_package_prefix(package), 'lib', package, name))
    with domain_lease() as domain:
        commands = [[node('vdp_plant', 'recorder'), '--ros-args', '-p', f'bag:={bag}'],
                    [sys.executable, str(script), '--ros-args', '-r', '__node:=ff_controller'],
                    [node('vdp_plant', 'plant'), '--ros-args', '-p', 't_end:=1.0']]
        procs = [subprocess.Popen(argv, env=run_environment(domain), stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True) for argv in commands]
        outputs = [proc.communicate(timeout=90)[0] for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0, 0], outputs
    record = read_run(bag)
    want = simulate(make_control_law('ff', 5.0, 1.0), time_grid(0.01, 1.0), 1.0)
    assert record.counts['/vdp/command'] == record.counts['/vdp/state'] == 101
    assert np.array_equal(record.force, np.array(want.force))
    assert np.array_equal(record.x, np.array(want.x)) and np.array_equal(record.v, np.array(want.v))
