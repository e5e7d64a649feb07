"""Sweeps and analysis on a Dask cluster (`distributed`): each run of a sweep, and each
bag to analyse, is a task.

A run's task runs on its worker's host, in a ROS domain no other run there holds, on the
worker process's own persistent graphs (GraphWorker); it records the bag into a
temporary folder there and returns the bag's files, which the client writes into the
sweep's folder.  Bags therefore reach the client whether or not the workers share its
file system, and a run is written once, by the client, from the one result its future
gives: a worker that dies mid-run leaves nothing in the sweep's folder, and the scheduler
runs the task again on another worker.  A run that fails by itself returns its failed
result, which is reported, not retried.  distributed is imported only when a scheduler
is given.
"""

import argparse
import shutil
import tempfile
import time
import uuid
from dataclasses import replace
from pathlib import Path

from vdp_plant.errors import ParameterError

from .cluster_tls import client_security
from .launcher.result import logs_folder

CONNECT_TIMEOUT_S = 5.0
RETRIES = 1  # a task that raised (not a run that failed: that returns its result)
STOP_POLL_S = 0.5


def scheduler_address(text: str) -> str:
    """argparse type of --scheduler: tcp://HOST:PORT or tls://HOST:PORT."""
    scheme, sep, rest = text.partition('://')
    host, colon, port = rest.rpartition(':')
    if scheme not in ('tcp', 'tls') or not sep or not colon or not host or \
            not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f'must be tcp://HOST:PORT or tls://HOST:PORT, '
                                         f'got {text!r}')
    return text


def connect(address: str):
    """A Client of the scheduler at `address`, with the TLS certificates of Dask's
    configuration for tls:// (cluster_tls.py); a ParameterError (exit 2) if none answers
    or it refuses this client."""
    from distributed import Client
    from distributed.comm.core import FatalCommClosedError
    security = client_security(address)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False,
                      security=security)
    except FatalCommClosedError as error:  # the TLS handshake failed: not a missing server
        why = getattr(error.__cause__, 'verify_message', None) or error
        raise ParameterError(f'scheduler: {address} and this client do not accept each '
                             f"other's TLS certificates (a set of another CA?): {why}") from None
    except (OSError, TimeoutError) as error:
        raise ParameterError(f'scheduler: no Dask scheduler answers at {address} (within '
                             f'{CONNECT_TIMEOUT_S:g} s: {type(error).__name__})') from None


# --- on the worker -----------------------------------------------------------------

_GRAPHS = None  # this worker process's persistent graphs (a GraphPool), made by its first run


class _StopFlag:
    """An interrupt for GraphWorker.run that reads the sweep's stop Event on the scheduler,
    at most every STOP_POLL_S."""

    def __init__(self, name):
        from distributed import Event
        self.event, self.checked, self.value = Event(name), 0.0, False

    def is_set(self):
        if not self.value and time.monotonic() - self.checked > STOP_POLL_S:
            self.checked = time.monotonic()
            try:
                self.value = self.event.is_set()
            except Exception:  # noqa: BLE001 - the scheduler went away: stop
                self.value = True
        return self.value


def run_task(config, stop_event: str):
    """Run `config` on one of this worker's graphs, into a temporary folder; returns
    (RunResult, {file name: bytes} of the bag, {file name: bytes} of its logs folder, kept
    where a process hung)."""
    global _GRAPHS
    from .launcher.persistent import GraphPool
    stop = _StopFlag(stop_event)
    if stop.is_set():
        return None, {}, {}  # the sweep was stopped before this run started: it is not run
    if _GRAPHS is None:
        _GRAPHS = GraphPool()
    folder = Path(tempfile.mkdtemp(prefix='vdp-task-'))
    try:
        local = replace(config, bag=str(folder / Path(config.bag).name))
        result = _GRAPHS.run(local, stop)
        return result, bag_files(local.bag), bag_files(logs_folder(local.bag))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def bag_files(bag: str | Path) -> dict:
    """{file name: bytes} of a bag's folder ({} if there is none): how a bag travels."""
    bag = Path(bag)
    return {p.name: p.read_bytes() for p in bag.iterdir() if p.is_file()} \
        if bag.is_dir() else {}


def write_bag_files(bag: str | Path, files: dict) -> None:
    """Write a bag's `files` as the folder `bag`, which appears whole or not at all."""
    bag = Path(bag)
    partial = bag.with_name(bag.name + '.part')
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name, data in files.items():
        (partial / name).write_bytes(data)
    partial.rename(bag)


def analyze_task(name: str, files: dict):
    """analyzed_or_problem of a bag sent as its files."""
    from .analysis.runs import analyzed_or_problem
    folder = Path(tempfile.mkdtemp(prefix='vdp-analyze-'))
    try:
        write_bag_files(folder / name, files)
        return analyzed_or_problem(folder / name)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# --- on the client -----------------------------------------------------------------

class ClusterRunner:
    """Submits a sweep's runs to the cluster and writes each returned bag into place."""

    def __init__(self, address: str):
        from distributed import Event
        self.client = connect(address)
        self.token = uuid.uuid4().hex[:12]
        self.stop_name = f'vdp-sweep-stop-{self.token}'
        self.stop_event = Event(self.stop_name, client=self.client)

    def dashboard_line(self) -> str:
        """Where the scheduler's dashboard is (bokeh), said when a sweep starts."""
        try:
            return f"sweep: the cluster's dashboard: {self.client.dashboard_link}"
        except KeyError:  # no dashboard among the scheduler's services
            return (f'sweep: the scheduler at {self.client.scheduler.address} has no '
                    'dashboard (started with --no-dashboard, or without bokeh)')

    def submit(self, config):
        return self.client.submit(run_task, config, self.stop_name, retries=RETRIES,
                                  key=f'vdp-run-{Path(config.bag).name}-{self.token}',
                                  pure=False)

    def as_completed(self, futures):
        from distributed import as_completed
        return as_completed(futures, loop=self.client.loop)

    @staticmethod
    def collect(future, bag: str):
        """The RunResult of a finished task, its bag written to `bag` (replacing any);
        None for a run the sweep was stopped before."""
        result, files, logs = future.result()
        if result is None:
            return None
        bag = Path(bag)
        if bag.exists():
            shutil.rmtree(bag)
        if files:
            write_bag_files(bag, files)
        shutil.rmtree(logs_folder(bag), ignore_errors=True)
        if logs:
            write_bag_files(logs_folder(bag), logs)
        future.release()
        return replace(result, bag=str(bag), stacks=str(logs_folder(bag)) if logs else None)

    def stop(self, futures, wait_s=20.0):
        """Ctrl-C: the runs under way stop (their bags are closed, marked incomplete) and
        the others do not start; waits until every task has answered or wait_s."""
        self.stop_event.set()
        deadline = time.monotonic() + wait_s
        while not all(future.done() for future in futures) and time.monotonic() < deadline:
            time.sleep(0.05)

    def close(self):
        self.client.close()


def analyze_on_cluster(address: str, bags: list, in_flight: int = 32) -> list:
    """analyzed_or_problem of each bag, as tasks on the cluster, in the order of `bags`.
    Each bag travels as its files, so the workers need not see the client's file system;
    at most `in_flight` bags are held in memory at once."""
    from distributed import as_completed
    client = connect(address)
    results, waiting = [None] * len(bags), list(enumerate(bags))[::-1]

    def submit():
        position, bag = waiting.pop()
        future = client.submit(analyze_task, Path(bag).name, bag_files(bag), pure=False)
        positions[future.key] = position
        return future
    try:
        positions = {}
        running = as_completed([submit() for _ in range(min(in_flight, len(waiting)))],
                               loop=client.loop)
        for future in running:
            results[positions.pop(future.key)] = future.result()
            future.release()
            if waiting:
                running.add(submit())
        return results
    finally:
        client.close()
