"""Runs on a persistent graph (a worker process that runs composed runs one after the
other) give the bags of fresh runs, for every controller and after a failed or diverged
run; a worker that dies is started again and its run retried."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from helpers import assert_same_bag, ended, step_payloads, wait_for
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.persistent import GraphWorker
from vdp_plant.bag import read_messages


@pytest.fixture
def worker():
    graph = GraphWorker()
    yield graph
    graph.close()


def run_info_but_the_bag_path(bag):
    """Every node's run info, by node, with the recorder's bag path left out."""
    infos = {}
    for msg in read_messages(bag)[0]['/vdp/run_info'].messages:
        info = json.loads(msg.data)
        if info['role'] == 'recorder':
            info.pop('bag')
            info['parameters'].pop('bag')
        infos[info['node']] = info
    return infos


def same_bag(episode_bag, fresh_bag):
    """Identical step payloads and status, and the same run info but for the bag's path."""
    assert step_payloads(episode_bag) == step_payloads(fresh_bag)
    # (Serialized status strings may end in other padding within one process.)
    assert read_run(episode_bag).status == read_run(fresh_bag).status
    assert run_info_but_the_bag_path(episode_bag) == run_info_but_the_bag_path(fresh_bag)


def test_episodes_after_each_other_give_the_bags_of_fresh_runs(worker, tmp_path):
    """Every controller (MPC keeps a warm start, DPC a policy), and a diverged, a refused
    and a failed episode in between, each with the status it must have."""
    sequence = [
        ('finished', RunConfig(bag='', controller='ff', t_end=3.0)),
        ('finished', RunConfig(bag='', controller='fb', t_end=3.0, mu=3.0)),
        ('diverged', RunConfig(bag='', controller='c', t_end=20.0,
                               params={'plant': {'state_bound': 3.0}})),  # on its way to L = 5
        ('finished', RunConfig(bag='', controller='pidoc', t_end=3.0, lam=3.0)),
        ('refused', RunConfig(bag='', controller='pidoc', t_end=60.0)),  # past its span
        ('finished', RunConfig(bag='', controller='mpc', t_end=3.0, mu=5.0)),
        # A recorder that waits for an observer nobody starts: the plant gives up.
        ('failed', RunConfig(bag='', controller='ff', t_end=1.0, params={
            'recorder': {'require_info': ['plant', 'controller', 'observer']},
            'plant': {'startup_timeout': 1.0}})),
        ('finished', RunConfig(bag='', controller='dpc', t_end=3.0, mu=3.0, lam=5.0)),
        ('finished', RunConfig(bag='', controller='mpc', t_end=3.0)),  # a new warm start
        ('finished', RunConfig(bag='', controller='c', t_end=3.0, noise_std=0.05,
                               noise_seed=2, disturbance=('sine', 0.5, 1.0, 2.0))),
        ('finished', RunConfig(bag='', controller='ff', t_end=3.0, switch_at=((1.0, 'c'),))),
    ]
    for i, (status, config) in enumerate(sequence):
        config.bag = str(tmp_path / f'episode{i}')
        result = worker.run(config)
        assert result.status == status, result.summary()
        if status in ('finished', 'diverged'):
            # A fresh run computed directly: test_direct_backend holds its bag to a fresh
            # composed run's, and test_loop that to separate processes'.
            fresh = RunConfig(**{**config.__dict__, 'backend': 'direct',
                                 'bag': str(tmp_path / f'fresh{i}')})
            want = run(fresh)
            assert (want.status, want.steps) == (status, result.steps), want.summary()
            assert_same_bag(fresh.bag, config.bag)
    assert worker.started == 1  # the failed and diverged runs did not stop the worker


def test_a_worker_that_dies_is_started_again_and_its_run_retried(worker, tmp_path):
    worker.ensure_started()
    victim = worker.proc.pid

    def kill_soon():
        deadline = time.monotonic() + 30
        while not list(Path(tmp_path, 'bag').glob('*.mcap')) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(victim, signal.SIGKILL)
    killer = threading.Thread(target=kill_soon)
    killer.start()
    config = RunConfig(bag=str(tmp_path / 'bag'), controller='ff', t_end=20.0)
    fresh = RunConfig(bag=str(tmp_path / 'fresh'), controller='ff', t_end=20.0)
    with ThreadPoolExecutor(max_workers=1) as beside:  # in a domain of its own
        wanted = beside.submit(run, fresh)
        result = worker.run(config)
        killer.join()
        assert wanted.result().ok
    assert result.ok, result.summary()
    assert worker.started == 2 and worker.proc.pid != victim
    same_bag(config.bag, fresh.bag)


OWNER = '''
import sys
from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.persistent import GraphWorker
graph = GraphWorker()
graph.ensure_started()
print(graph.workdir, graph.proc.pid, flush=True)
graph.run(RunConfig(bag=sys.argv[1], controller='ff', t_end=20.0))
'''


def test_a_graph_whose_owner_is_killed_mid_run_ends_and_removes_its_folder(tmp_path):
    """The owner (a sweep, a cluster worker) SIGKILLed while its graph is in a run: the
    graph ends that run, finds no one to answer, and removes the folder of its parameter
    files and logs: a killed sweep leaves no folder behind."""
    bag = tmp_path / 'bag'
    owner = subprocess.Popen([sys.executable, '-c', OWNER, str(bag)], stdout=subprocess.PIPE,
                             text=True)
    workdir, graph = owner.stdout.readline().split()
    wait_for(lambda: list(bag.glob('*.mcap')), 30, owner)
    assert Path(workdir, 'episode.log').exists()  # its run is under way
    owner.kill()
    owner.wait()
    wait_for(lambda: ended(int(graph)), 30)
    assert not Path(workdir).exists()


def test_the_worker_reads_the_metrics_of_the_bag_it_wrote(worker, tmp_path, monkeypatch):
    """A sweep's index metrics of a run on a persistent graph come from its worker, which
    reads the bag it has just written (so the sweep's jobs read theirs side by side), and
    so do the status and the step count of its result, from the same read of the bag's
    metadata: this process is kept from reading either, and the result still has the
    bag's status, steps and metrics, a diverged run's infinite error too, as analyze_bag
    and bag_outcome give them."""
    import numpy as np

    from vdp_bringup.analysis.runs import analyze_bag
    from vdp_bringup.launcher import result as result_module
    from vdp_plant.bag import bag_metadata
    from vdp_plant.run_info import STATUS_KEY
    monkeypatch.setattr(result_module, 'analyzed_or_problem',
                        lambda bag: pytest.fail(f'{bag} was read in the sweep\'s process'))
    monkeypatch.setattr(result_module, 'bag_metadata',
                        lambda bag: pytest.fail(f'{bag} metadata read in the sweep\'s process'))
    for status, config in (
            ('finished', RunConfig(bag=str(tmp_path / 'c'), controller='c', t_end=3.0,
                                   noise_std=0.05, backend='direct')),
            ('finished', RunConfig(bag=str(tmp_path / 'ff'), controller='ff', t_end=3.0)),
            ('diverged', RunConfig(bag=str(tmp_path / 'diverged'), controller='c', t_end=20.0,
                                   params={'plant': {'state_bound': 3.0}}))):
        result = worker.run(config)
        assert result.status == status, result.summary()
        custom, steps = result_module.bag_outcome(config.bag, bag_metadata(config.bag))
        assert custom[STATUS_KEY]['state'] == status and result.steps == steps > 1
        np.testing.assert_equal(result.metrics.to_dict(),
                                analyze_bag(config.bag).metrics.to_dict())
    assert result.metrics.rms_last20 == float('inf')
