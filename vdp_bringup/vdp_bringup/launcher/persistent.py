"""Runs on a persistent graph: a worker process (vdp_bringup worker) that runs composed
runs one after the other in a ROS domain of its own, so that a sweep pays for starting
processes and importing rclpy, rosbags and torch once per worker, not once per run.

A run on a worker gives the bag of a fresh composed run: every episode has a new ROS
context and new nodes.  A run on the direct backend is an episode too, its nodes on a
vdp_plant.direct transport instead of an executor.  A worker that dies is started again
and its run retried once.  A worker whose teardown of a run hangs answers for that run,
then ends, and the next run starts a new one: no run is lost or repeated, and the run's
result carries a warning.
"""

import json
import queue
import select
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

from vdp_plant.teardown import GRAPH_CUT_SHORT_EXIT

from ..controllers import WORKER
from .config import RunConfig
from .domains import domain_lease
from .executables import commands, executable
from .params_file import write_params_files
from .prepare import prepare_bag_path, run_timeout
from .processes import dump_stacks
from .result import RunResult, measured, outcome
from .shared_memory import kill_and_free
from .start import keep_logs, run_environment

WORKER_DIED = None  # what an episode gives when its worker went away
NO_BAG_ANSWER = (None, None)  # (metrics, bag_outcome): the worker gave neither


class GraphWorker:
    """One persistent graph process; not thread-safe: one run at a time."""

    def __init__(self, base: str | None = None, compiled_after: int | None = None):
        # Removed by close(), or by the worker process once its input ends (this process
        # killed): `base`, a folder to keep it in (a cluster worker's own).
        self.workdir = Path(tempfile.mkdtemp(prefix='vdp-worker-', dir=base))
        # The worker's own default (worker.COMPILED_AFTER) unless given.
        self.options = [] if compiled_after is None else ['--compiled-after', str(compiled_after)]
        self.stack = ExitStack()
        self.domain_id = self.stack.enter_context(domain_lease())
        self.proc = None
        self.started = 0  # how many times the worker process was started

    def ensure_started(self):
        if self.proc is not None and self.proc.poll() is None:
            return
        with open(self.workdir / 'worker.log', 'a') as log:
            self.proc = subprocess.Popen(
                [executable(*WORKER), '--workdir', str(self.workdir), *self.options],
                env=run_environment(self.domain_id), text=True,
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log,
                start_new_session=True,
                # The graph holds its domain's lock too: if this process dies (a killed
                # sweep or cluster worker), the graph ends its episode and then its input,
                # and no other run on this host gets the domain before it has ended.
                pass_fds=(self.domain_id.lock_fd,))
        self.started += 1

    def episode(self, args, log, timeout, interrupt, direct=False, bag=None):
        """Run one episode (on the direct backend: `direct`); (its exit code, 'timeout', or
        WORKER_DIED; why its teardown was cut short, or None; the worker's answer on its
        `bag`: its metrics and bag_outcome, each None where it gave none)."""
        self.ensure_started()
        try:
            self.proc.stdin.write(json.dumps({'args': args, 'log': str(log),
                                              'direct': direct, 'bag': bag}) + '\n')
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            return WORKER_DIED, None, NO_BAG_ANSWER
        deadline = time.monotonic() + timeout
        while True:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.05)
            if ready:
                line = self.proc.stdout.readline()
                if not line:
                    return self.died()
                answer = json.loads(line)
                if answer.get('teardown'):
                    self.retire()
                return answer['exit_code'], answer.get('teardown'), \
                    (answer.get('metrics'), answer.get('outcome'))
            if interrupt is not None and interrupt.is_set():
                self.proc.send_signal(signal.SIGINT)  # the episode closes its bag
                interrupt = None
                deadline = min(deadline, time.monotonic() + 10.0)
            if time.monotonic() > deadline:
                dump_stacks('composed', self.proc, self.workdir)
                self.kill()
                return 'timeout', None, NO_BAG_ANSWER

    def died(self):
        """The worker went away without an answer: killed (WORKER_DIED), or it ended itself
        after a teardown that held the GIL, its run done (then the bag tells how it went)."""
        self.retire()
        if self.proc.returncode == GRAPH_CUT_SHORT_EXIT:
            return 0, 'teardown cut short in native code holding the GIL (see the log)', \
                NO_BAG_ANSWER
        return WORKER_DIED, None, NO_BAG_ANSWER

    def retire(self):
        """The worker ends itself after a teardown it cut short: wait for it (kill it if
        it does not end), so that the next run starts a new one."""
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.kill()

    def run(self, config: RunConfig, interrupt: threading.Event | None = None) -> RunResult:
        """Run `config` on this graph (composed); a RunResult as run() gives."""
        grid = config.validated()
        prepare_bag_path(config.bag, config.overwrite)
        timeout = run_timeout(config, grid)
        config = replace(config, composed=True)
        started = time.monotonic()
        log = self.workdir / 'episode.log'
        argv = commands(config, write_params_files(self.workdir, config))['composed']
        stopping = lambda: interrupt is not None and interrupt.is_set()  # noqa: E731
        for _ in range(2):  # a worker that died: start it again, the run once more
            code, teardown, (metrics, facts) = self.episode(
                argv, log, timeout, interrupt, direct=config.backend == 'direct',
                bag=str(config.bag))
            if code is not WORKER_DIED or stopping():
                break  # an interrupted run is not retried: its bag stays as it is
            self.kill()
            if Path(config.bag).exists():
                shutil.rmtree(config.bag)
        interrupted = code == 130 or stopping()
        culprit = 'timeout' if code == 'timeout' else \
            'composed' if code is WORKER_DIED or code == 2 or code < 0 else None
        returncode = -9 if code in ('timeout', WORKER_DIED) else code
        logs = {'composed': log.read_text(errors='replace') if log.exists() else ''}
        stuck = {'composed'} if code == 'timeout' else set()
        stacks = keep_logs(self.workdir, config.bag) if stuck or teardown else None
        result = outcome(config, {'composed': SimpleNamespace(returncode=returncode)}, logs,
                         culprit, interrupted, time.monotonic() - started, timeout,
                         stuck=stuck, stacks=stacks, bag_facts=facts)
        if teardown:
            result.warnings.append(f'the graph was replaced: {teardown}')
        return measured(result, metrics)

    def kill(self):
        if self.proc is not None and self.proc.poll() is None:
            kill_and_free(self.proc)

    def close(self):
        """End the worker (end of input) and give its domain back."""
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(10)
            except (OSError, subprocess.TimeoutExpired):
                self.kill()
        self.stack.close()
        shutil.rmtree(self.workdir, ignore_errors=True)


class GraphPool:
    """Persistent graphs shared by threads: a run takes an idle one (or starts one when
    none is idle) and gives it back when it ends."""

    def __init__(self, size: int = 0, base: str | None = None):
        self.idle = queue.SimpleQueue()
        self.graphs, self.base = [], base
        for _ in range(size):  # started up front: their domains are leased at once
            self.idle.put(self.new_graph())

    def new_graph(self) -> GraphWorker:
        self.graphs.append(GraphWorker(self.base))
        return self.graphs[-1]

    def run(self, config: RunConfig, interrupt=None) -> RunResult:
        """GraphWorker.run on an idle graph."""
        try:
            graph = self.idle.get_nowait()
        except queue.Empty:
            graph = self.new_graph()
        try:
            return graph.run(config, interrupt)
        finally:
            self.idle.put(graph)

    def close(self):
        for graph in self.graphs:
            graph.close()
