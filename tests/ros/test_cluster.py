"""Sweeps and analysis on a real Dask cluster: a `dask scheduler` and `dask worker`
processes started here (random free ports, stopped at the end), on localhost or with the
workers in two network namespaces joined by a veth pair."""

import csv
import functools
import json
import os
import re
import signal
import socket
import subprocess
import sys
import urllib.request
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import pytest

from helpers import (
    CountingConfig,
    RaisingConfig,
    ended,
    interrupt_when,
    network_hosts,
    step_payloads,
    veth_bytes,
    wait_for,
)
from skips import is_root_with_ip, skip_unless
from vdp_bringup.cluster import ClusterRunner
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, index_row, sweep
from vdp_plant.bag import custom_data

ROOT = Path(__file__).resolve().parents[2]
VDP = str(ROOT / 'scripts' / 'vdp')
SPEC = SweepSpec(cases=[Case(1.0, 5.0), Case(3.0, 5.0)], controllers=['ff', 'c'], t_end=2.0,
                 vary={'noise_std': ['0', '0.05']})  # 8 runs, named as by the command line


def free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def with_dask_config(folder):
    """The environment with Dask's configuration in `folder` only (None: no DASK_CONFIG)."""
    env = {k: v for k, v in os.environ.items() if k != 'DASK_CONFIG'}
    return dict(env, DASK_CONFIG=str(folder)) if folder else env


def dask(*args, prefix=(), log, config=None):
    """A `dask` command of the venv, in a process group of its own; its Python finds the
    tests' helpers too (a task may carry a class of theirs)."""
    path = os.pathsep.join(filter(None, [str(ROOT / 'tests'), os.environ.get('PYTHONPATH')]))
    return subprocess.Popen([*prefix, str(Path(sys.executable).parent / 'dask'), *args],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env=dict(with_dask_config(config), PYTHONPATH=path))


def wait_for_workers(address, count, prefix=(), timeout=60, config=None):
    script = ('import sys, time\nfrom distributed import Client\n'
              f'c = Client({address!r}, timeout=30)\n'
              f'c.wait_for_workers({count}, timeout={timeout})\n'
              'print(len(c.scheduler_info()["workers"]))')
    out = subprocess.run([*prefix, sys.executable, '-c', script], capture_output=True,
                         text=True, timeout=timeout + 30, env=with_dask_config(config))
    assert out.returncode == 0 and out.stdout.strip() == str(count), out.stderr


@contextmanager
def cluster(tmp_path, hosts=None, tls=None, dashboard=False):
    """tcp://ADDRESS:PORT of a scheduler with two workers (one thread each); `hosts`:
    [(prefix, address)] of the scheduler's and each worker's network namespace; `tls`: the
    folder of a `vdp cluster-certs` set, which every process then uses (tls://)."""
    hosts = hosts or [((), '127.0.0.1')] * 3
    port = free_port()
    (scheduler_prefix, scheduler_ip), *workers = hosts
    address = f"{'tls' if tls else 'tcp'}://{scheduler_ip}:{port}"
    board = ['--dashboard-address', f'{scheduler_ip}:{free_port()}'] if dashboard \
        else ['--no-dashboard']
    processes = []
    try:
        with open(tmp_path / 'scheduler.log', 'w') as log:
            processes.append(dask('scheduler', '--host', scheduler_ip, '--port', str(port),
                                  *board, prefix=scheduler_prefix, log=log, config=tls))
        for i, (prefix, ip) in enumerate(workers):
            with open(tmp_path / f'worker{i}.log', 'w') as log:
                processes.append(dask('worker', address, '--nthreads', '1', '--host', ip,
                                      '--no-dashboard', '--name', f'w{i}', '--local-directory',
                                      str(tmp_path / 'scratch'), prefix=prefix, log=log,
                                      config=tls))
        wait_for_workers(address, len(workers), scheduler_prefix, config=tls)
        yield address
    finally:
        for proc in processes:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in processes:
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


def index(folder):
    with open(Path(folder, 'index.csv'), newline='') as stream:
        return list(csv.DictReader(stream))


def comparable(rows):
    return [{k: v for k, v in row.items() if k not in ('wall_s', 'bag')} for row in rows]


def assert_same_sweep(folder, local):
    assert comparable(index(folder)) == comparable(index(local))
    for row in index(local):
        assert step_payloads(Path(folder, row['name'])) == step_payloads(row['bag'])


@pytest.fixture(scope='module')
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp('local')
    rows = sweep(SPEC, out, jobs=2, progress=False)
    assert all(row['status'] == 'finished' for row in rows) and len(rows) == 8
    return out


@pytest.fixture(scope='module')
def shared_cluster(tmp_path_factory):
    """One scheduler and two workers for the tests that leave them as they found them
    (their persistent graphs carry over, as they do from one sweep to the next)."""
    with cluster(tmp_path_factory.mktemp('shared-cluster')) as address:
        yield address


def test_a_sweep_on_the_cluster_gives_the_local_bags_and_index(tmp_path, local_sweep,
                                                               shared_cluster):
    address = shared_cluster
    rows = sweep(SPEC, tmp_path / 'runs', progress=False, scheduler=address)
    assert [row['status'] for row in rows] == ['finished'] * 8
    assert_same_sweep(tmp_path / 'runs', local_sweep)
    # Skip finished: a second sweep runs nothing and keeps the index.
    again = sweep(SPEC, tmp_path / 'runs', progress=False, scheduler=address)
    assert {row['reason'] for row in again} == {'kept from an earlier sweep'}
    # The analysis on the same cluster gives the local analysis's tables.
    for flag in ([], ['--scheduler', address]):
        report = tmp_path / f"report{len(flag)}"
        done = subprocess.run([VDP, 'analyze', str(tmp_path / 'runs'), '--out',
                               str(report), *flag], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    for table in ('table4_relative_error.csv', 'robust_metrics.csv', 'robustness.csv'):
        assert (tmp_path / 'report0' / table).read_text() == \
            (tmp_path / 'report2' / table).read_text()


def test_a_worker_killed_mid_run_twice_loses_nothing(tmp_path):
    """A worker process killed in the middle of a run, twice (its nanny starts it again):
    each killed run is run again elsewhere, and every run is in the index once."""
    # 10 runs of 6,001 steps, 1.5-4 s each: with 6, a fast hour's sweep had once ended
    # before the second kill found a run under way (the graphs start sooner since the
    # learned controllers' nodes import no torch).
    mus = (1.0, 2.0, 3.0, 4.0, 5.0)
    spec = SweepSpec(cases=[Case(mu, 5.0) for mu in mus], controllers=['ff', 'c'], t_end=60.0)
    with cluster(tmp_path) as address:
        proc = subprocess.Popen([VDP, 'sweep', '--mu', ','.join(f'{mu:g}' for mu in mus),
                                 '--controllers', 'ff,c',
                                 '--t-end', '60', '--quiet', '--scheduler', address,
                                 '--out', str(tmp_path / 'runs')],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        folders = []
        for _ in range(2):  # each orphan looked at at once: its episode ends in seconds
            killed = kill_a_busy_worker(address)
            assert killed is not None, 'no worker was found running a task'
            assert_the_graph_ends_and_holds_its_domain_until_then(killed)
            assert len(killed['folders']) == 2, killed  # the graph's, the task's bag
            folders += killed['folders']
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr
    rows = index(tmp_path / 'runs')
    assert sorted(row['name'] for row in rows) == sorted(name for name, *_ in spec.runs())
    assert {row['status'] for row in rows} == {'finished'} and len(rows) == len(spec.runs())
    assert {row['steps'] for row in rows} == {'6001'}
    assert sorted(p.name for p in (tmp_path / 'runs').iterdir()) == \
        sorted([row['name'] for row in rows] + ['index.csv'])  # no partial or second bag
    # Nor on the workers' host: the killed runs' folders (a partial bag, the graph's
    # files) went with the worker's own, which its nanny's next worker removed.
    assert [folder for folder in folders if Path(folder).exists()] == []


def test_a_direct_sweep_on_the_cluster_gives_the_dds_bags_and_index(tmp_path, local_sweep,
                                                                     shared_cluster):
    """Each run a task, on the workers' persistent graphs: the local DDS sweep's bags."""
    rows = sweep(replace(SPEC, backend='direct'), tmp_path / 'runs', progress=False,
                 scheduler=shared_cluster)
    assert [row['status'] for row in rows] == ['finished'] * 8
    assert_same_sweep(tmp_path / 'runs', local_sweep)
    assert {custom_data(row['bag'])['vdp.launch']['backend'] for row in rows} == {'direct'}


def submitted(address, config):
    """The index row of `config` run as one task on the cluster at `address`."""
    row = {'name': Path(config.bag).name, 'bag': config.bag}
    runner = ClusterRunner(address)
    try:
        return index_row(row, runner.collect, runner.submit(config))
    finally:
        runner.close()


def test_a_task_that_raises_is_retried_once_then_reported(tmp_path, shared_cluster):
    attempts = tmp_path / 'attempts'
    bag = tmp_path / 'ff_mu1_lam5'
    done = submitted(shared_cluster, RaisingConfig(bag=str(bag), attempts=str(attempts)))
    assert done['status'] == 'failed' and done['reason'] == 'this worker cannot start the run'
    assert attempts.read_text().splitlines() == ['attempt', 'attempt']  # once, then once more
    assert not bag.exists()


FAILING_BY_THEMSELVES = {
    'diverged': ({'controller': 'ff', 't_end': 20.0, 'params': {'plant': {'state_bound': 3.0}}},
                 'diverged at t='),
    'refused': ({'controller': 'mpc', 'params': {'controller': {'horizon': 0}}},
                'horizon: must be a whole number of steps >= 1, got 0'),
    'timed out': ({'controller': 'ff', 't_end': 50.0, 'timeout': 3.0,
                   'params': {'controller': {'step_delay': 0.01}}},
                  'the run did not end within its 3 s limit'),
}


@pytest.mark.parametrize('how', sorted(FAILING_BY_THEMSELVES))
def test_a_run_that_fails_by_itself_is_reported_and_not_retried(tmp_path, shared_cluster, how):
    fields, says = FAILING_BY_THEMSELVES[how]
    attempts = tmp_path / 'attempts'
    done = submitted(shared_cluster, CountingConfig(bag=str(tmp_path / 'b'),
                                                    attempts=str(attempts), **fields))
    assert says in done['reason'], done
    assert done['status'] != 'finished'
    assert attempts.read_text().splitlines() == ['attempt']  # once: its result is the answer


def kill_a_busy_worker(address, timeout=60):
    """SIGKILL a worker process while it is 1 s into a run; at once, its worker gone, the
    ROS domains the processes it had started (its graph) hold, and what a lease of each
    says then: {children, held: {pid: [domain]}, refused: [[domain, why]], folders: of the
    run's log and bag}, or None where
    it found no busy worker.  At once: the orphan of a run of a fast hour ends within a
    second of its worker."""
    script = f'''
import json, os, signal, sys, time
sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
import psutil
from distributed import Client
from helpers import ended, held_domains
from vdp_bringup.launcher.domains import domain_lease
from vdp_plant.errors import ParameterError
client = Client({address!r}, timeout=30)
pids = client.run(os.getpid)
deadline = time.monotonic() + {timeout}
def graph_of(pid):  # the worker's persistent graph in a run: (it, its log's and bag's paths)
    for child in psutil.Process(pid).children(recursive=True):
        try:
            files = [f.path for f in child.open_files()
                     if f.path.endswith(('episode.log', '.mcap'))]
            if any(part.endswith('vdp_bringup/worker') for part in child.cmdline()) and \\
                    {{os.path.splitext(f)[1] for f in files}} == {{'.log', '.mcap'}}:
                return child, files
        except psutil.Error:
            pass
def refusal(domain):
    try:
        with domain_lease(domain):
            return 'leased'
    except ParameterError as error:
        return str(error)
while time.monotonic() < deadline:
    busy = [w for w, keys in client.processing().items() if keys]
    if busy and graph_of(pids[busy[0]]):  # the run is under way in its graph
        time.sleep(1.0)
        # Still (or again) in an episode: a run that ended in that second leaves its graph
        # between episodes, which ends on its input's end at once, holding nothing to see.
        worker = pids[busy[0]]
        graph = graph_of(worker)
        if graph:
            # Where the run keeps its files: its graph's log, its task's bag.
            folders = sorted({{os.path.dirname(f) for f in graph[1]}})
            children = [p.pid for p in psutil.Process(worker).children(recursive=True)]
            os.kill(worker, signal.SIGKILL)
            while not ended(worker):  # its own copy of the domain's lock closes with it
                time.sleep(0.001)
            held = {{pid: sorted(held_domains(pid)) for pid in children if not ended(pid)}}
            refused = [[domain, refusal(domain)] for domain in sorted(set().union(*held.values()))]
            print(json.dumps({{'children': children, 'held': held, 'refused': refused,
                              'folders': folders}}))
            sys.exit(0)
    time.sleep(0.05)
sys.exit(1)
'''
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=timeout + 30)
    return json.loads(done.stdout) if done.returncode == 0 else None


def assert_the_graph_ends_and_holds_its_domain_until_then(killed):
    """docs/cluster.md: a graph process that outlives its killed worker ends its episode
    and then ends, and no other run on the host gets its domain before it has."""
    graphs = {int(pid): domains for pid, domains in killed['held'].items() if domains}
    assert graphs, f"none of {killed['children']} outlived its worker holding a domain"
    said = dict(killed['refused'])
    for pid, domains in graphs.items():
        for domain in domains:
            assert 'is held by another run' in said[domain], killed
        wait_for(functools.partial(ended, pid), 60)


def test_ctrl_c_stops_the_runs_on_the_cluster_and_keeps_the_index(tmp_path, shared_cluster):
    address = shared_cluster
    proc = subprocess.Popen([VDP, 'sweep', '--mu', '1,2,3,4,5', '--controllers', 'ff,c',
                             '--t-end', '200', '--quiet', '--scheduler', address,
                             '--out', str(tmp_path / 'runs')], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    # Ctrl-C once the first run is in the index (runs of 20,000 steps, a few s each):
    # the next run on that worker has just started.
    first = lambda: (tmp_path / 'runs' / 'index.csv').exists()  # noqa: E731
    _, stderr = interrupt_when(proc, first, 0.5, timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == 'vdp sweep: interrupted'
    rows = index(tmp_path / 'runs')
    statuses = [row['status'] for row in rows]
    # Two workers: the runs under way were stopped and came back, closed and marked
    # incomplete; those not started never start.
    assert 'interrupted' in statuses and len(rows) < 10
    assert set(statuses) <= {'finished', 'interrupted'}
    bags = sorted(p.name for p in (tmp_path / 'runs').iterdir() if p.is_dir())
    assert bags == sorted(row['name'] for row in rows)
    # Nothing runs on after the sweep was stopped (the client waited for every task
    # to answer; the scheduler may take a moment to say so).
    wait_for(lambda: busy_workers(address) == 0, 10)


def busy_workers(address):
    script = (f'from distributed import Client\nc = Client({address!r}, timeout=30)\n'
              'print(sum(len(keys) for keys in c.processing().values()))')
    return int(subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                              timeout=60).stdout.strip())


def vdp_sweep_of_spec(out, address, config, *more):
    """SPEC's sweep by the command line, with Dask's configuration in `config`."""
    return subprocess.run([VDP, 'sweep', '--mu', '1,3', '--lam', '5', '--controllers', 'ff,c',
                           '--t-end', '2', '--vary', 'noise_std=0,0.05', '--scheduler', address,
                           '--out', str(out), *more], capture_output=True, text=True,
                          timeout=300, env=with_dask_config(config))


def test_a_tls_cluster_runs_the_sweeps_of_its_certificates_only(tmp_path, local_sweep):
    """A scheduler and workers with one set; a client with it gets the local bags and the
    dashboard's address; one without a set, or with another CA's, is refused (exit 2)."""
    for folder in ('certs', 'other'):
        made = subprocess.run([VDP, 'cluster-certs', str(tmp_path / folder)],
                              capture_output=True, text=True, timeout=60)
        assert made.returncode == 0, made.stderr
    with cluster(tmp_path, tls=tmp_path / 'certs', dashboard=True) as address:
        assert address.startswith('tls://')
        for config, says in ((None, f"scheduler: {address} needs this client's TLS "
                                    'certificates: export DASK_CONFIG=DIR'),
                             (tmp_path / 'other', f"scheduler: {address} and this client do "
                                                  "not accept each other's TLS certificates")):
            done = vdp_sweep_of_spec(tmp_path / 'refused', address, config)
            assert done.returncode == 2, done.stderr
            assert done.stderr.strip().splitlines()[-1].startswith(
                f'vdp sweep: error: {says}'), done.stderr
            assert not (tmp_path / 'refused').exists()
        done = vdp_sweep_of_spec(tmp_path / 'runs', address, tmp_path / 'certs')
        assert done.returncode == 0, done.stderr
        assert_same_sweep(tmp_path / 'runs', local_sweep)
        direct = vdp_sweep_of_spec(tmp_path / 'direct', address, tmp_path / 'certs',
                                   '--backend', 'direct')
        assert direct.returncode == 0, direct.stderr
        assert_same_sweep(tmp_path / 'direct', local_sweep)  # the bags of the DDS runs
        board = re.search(r"sweep: the cluster's dashboard: (http://\S+)", done.stderr)
        assert board, done.stderr
        with urllib.request.urlopen(board.group(1), timeout=30) as page:
            assert page.status == 200 and b'Dask' in page.read()
    # The other CA's client was turned away by the scheduler itself, in the handshake.
    assert 'TLS handshake failed' in (tmp_path / 'scheduler.log').read_text()


def test_a_bad_scheduler_is_refused_before_anything_runs(tmp_path):
    for address, message in (
            ('localhost:8786', 'argument --scheduler: must be tcp://HOST:PORT or '
                               "tls://HOST:PORT, got 'localhost:8786'"),
            (f'tcp://127.0.0.1:{free_port()}', 'scheduler: no Dask scheduler answers at')):
        done = subprocess.run([VDP, 'sweep', '--mu', '1', '--scheduler', address, '--out',
                               str(tmp_path / 'runs')], capture_output=True, text=True,
                              timeout=60)
        assert done.returncode == 2 and message in done.stderr.splitlines()[-1]
        assert not (tmp_path / 'runs').exists()


def test_analyze_with_a_dead_scheduler_exits_2_before_writing(tmp_path):
    runs = tmp_path / 'runs'
    runs.mkdir()
    assert run(RunConfig(bag=str(runs / 'ff'), controller='ff', t_end=0.5)).ok
    address = f'tcp://127.0.0.1:{free_port()}'  # nothing listens there
    done = subprocess.run([VDP, 'analyze', str(runs), '--scheduler', address, '--out',
                           str(tmp_path / 'report')], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines()[-1].startswith(
        f'vdp analyze: error: scheduler: no Dask scheduler answers at {address}')
    assert not (tmp_path / 'report').exists()


SUBNET = '10.213.9.'


@skip_unless(is_root_with_ip(), 'netns')
def test_workers_on_two_network_hosts_send_the_bags_back(tmp_path, local_sweep):
    with network_hosts(SUBNET, ('a', 'b')) as spaces:
        inside = {name: ('ip', 'netns', 'exec', ns) for name, (ns, _, _) in spaces.items()}
        hosts = [(inside['a'], spaces['a'][2]), (inside['a'], spaces['a'][2]),
                 (inside['b'], spaces['b'][2])]
        with cluster(tmp_path, hosts) as address:
            done = subprocess.run([*inside['a'], VDP, 'sweep', '--mu', '1,3', '--controllers',
                                   'ff,c', '--t-end', '2', '--vary', 'noise_std=0,0.05',
                                   '--quiet', '--scheduler', address, '--out',
                                   str(tmp_path / 'runs')], capture_output=True, text=True,
                                  timeout=240)
            assert done.returncode == 0, done.stderr
        assert_same_sweep(tmp_path / 'runs', local_sweep)
        # The second host's worker sent bags back over the veth: at least one whole bag.
        smallest = min(sum(f.stat().st_size for f in bag.iterdir())
                       for bag in (tmp_path / 'runs').iterdir() if bag.is_dir())
        assert veth_bytes(*spaces['b'][:2], 'tx') > smallest


def test_a_sweep_without_a_scheduler_imports_nothing_of_dask(tmp_path):
    """docs/cluster.md: without --scheduler no scheduler is needed, nor Dask itself."""
    script = ('import sys\nfrom vdp_bringup.cli import main\n'
              f"code = main(['sweep', '--mu', '1', '--controllers', 'ff', '--t-end', '0.5', "
              f"'--quiet', '--out', {str(tmp_path / 'runs')!r}])\n"
              "dask = sorted(m for m in sys.modules\n"
              "              if m.split('.')[0] in ('dask', 'distributed'))\n"
              'print(code, dask)\n')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=120)
    assert done.stdout.strip().splitlines()[-1] == '0 []', done.stdout + done.stderr
    assert (tmp_path / 'runs' / 'ff_mu1_lam5').is_dir()
