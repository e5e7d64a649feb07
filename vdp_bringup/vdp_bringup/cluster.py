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
is given.  The connection and how a bag travels are cluster_connection.py's, shared with
the analysis on a cluster (analysis/on_cluster.py).
"""

import shutil
import tempfile
import time
import uuid
from dataclasses import replace
from pathlib import Path

from .cluster_connection import bag_files, connect, worker_directory, write_bag_files
from .launcher.result import logs_folder, measured

RETRIES = 1  # a task that raised (not a run that failed: that returns its result)
STOP_POLL_S = 0.5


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
    from .launcher import run
    from .launcher.persistent import GraphPool
    stop = _StopFlag(stop_event)
    if stop.is_set():
        return None, {}, {}  # the sweep was stopped before this run started: it is not run
    if _GRAPHS is None:
        _GRAPHS = GraphPool(base=worker_directory())
    folder = Path(tempfile.mkdtemp(prefix='vdp-task-', dir=worker_directory()))
    try:
        local = replace(config, bag=str(folder / Path(config.bag).name))
        # A timing study, or a node of the user's own, in processes of their own.
        result = run(local, stop) if local.own_processes else _GRAPHS.run(local, stop)
        # The metrics here, on the worker: the client only writes the bag into place.
        result = measured(result)
        return result, bag_files(local.bag), bag_files(logs_folder(local.bag))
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
        return replace(result, bag=str(bag), stacks=str(logs_folder(bag)) if logs else None)

    @staticmethod
    def release(future):
        """Let the cluster forget a collected run's result (its bag's bytes)."""
        future.release()

    def stop(self, futures, wait_s=20.0):
        """Ctrl-C: the runs under way stop (their bags are closed, marked incomplete) and
        the others do not start; waits until every task has answered or wait_s."""
        self.stop_event.set()
        deadline = time.monotonic() + wait_s
        while not all(future.done() for future in futures) and time.monotonic() < deadline:
            time.sleep(0.05)

    def close(self):
        self.client.close()
