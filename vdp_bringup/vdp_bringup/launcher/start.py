"""Start a run's node graph from Python and report how it went.

`run(RunConfig(...))` starts recorder, controller and plant as separate
processes (the installed executables, found the way `ros2 run` finds them),
or all three in one `composed` process, in a ROS domain of their own with
localhost-only discovery, so that concurrent runs never see each other.
"""

import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from vdp_plant.protocol import ACK_TIMEOUT_S

from .config import RunConfig
from .domains import domain_lease
from .executables import commands, loop_environment
from .load import busy_processes
from .params_file import write_params_files
from .prepare import prepare_bag_path, run_timeout
from .processes import dump_stacks, stop, supervise
from .result import RunResult, logs_folder, outcome


def keep_logs(workdir, bag) -> str:
    """Copy a run's logs and native stack dumps from its `workdir` into the bag's logs
    folder (BAG.logs), for a run that had a process stopped for hanging; returns it."""
    folder = logs_folder(bag)
    folder.mkdir(exist_ok=True)
    for path in Path(workdir).iterdir():
        if path.suffix == '.log':
            shutil.copy(path, folder / path.name)
        elif path.suffix == '.txt':  # a dump belongs to this run alone
            shutil.move(path, folder / path.name)
    return str(folder)


def run_environment(domain_id: int) -> dict[str, str]:
    """The environment of a run's processes: its own ROS domain, localhost discovery, and
    the loop's environment (unless the user has set those variables)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    for name, value in loop_environment().items():
        env.setdefault(name, value)
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def run(config: RunConfig, interrupt: threading.Event | None = None,
        on_start: Callable[[dict[str, int]], None] | None = None) -> RunResult:
    """Run `config`'s graph to its end; returns a RunResult (never raises for a failed run).
    Setting the threading.Event `interrupt` stops the run as Ctrl-C does; `on_start` is
    called with {role: pid} once the processes are started (to watch them, or fault tests).
    A run on the direct backend runs in this process (direct.py)."""
    if config.backend == 'direct':
        from .direct import run_direct
        return run_direct(config, interrupt)
    grid = config.validated()
    prepare_bag_path(config.bag, config.overwrite)
    timeout = run_timeout(config, grid)
    workdir = tempfile.mkdtemp(prefix='vdp-run-')
    processes, logs, peaks, interrupted, culprit = {}, {}, {}, False, None
    stuck = set()  # the roles stopped for outliving their time, their stacks taken

    def on_hang(role, proc):
        if role not in stuck:
            stuck.add(role)
            dump_stacks(role, proc, workdir)
    started = time.monotonic()
    try:
        argvs = commands(config, write_params_files(workdir, config))
        with domain_lease(config.domain_id) as domain_id, busy_processes(config.cpu_load):
            env = run_environment(domain_id)
            for role, argv in argvs.items():
                with open(Path(workdir, f'{role}.log'), 'w') as log:
                    processes[role] = subprocess.Popen(
                        argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL, start_new_session=True,
                        pass_fds=(domain_id.lock_fd,))
            if on_start:
                on_start({role: proc.pid for role, proc in processes.items()})
            try:
                step_timeout = float(config.params.get('plant', {}).get('step_timeout', 5.0))
                culprit = supervise(processes, 'composed' if config.composed else 'plant',
                                    timeout, peaks, step_timeout + ACK_TIMEOUT_S + 5.0, interrupt,
                                    on_hang)
            except KeyboardInterrupt:
                interrupted = True
                stop(processes, on_hang=on_hang)
        wall = time.monotonic() - started
        for role in processes:
            logs[role] = Path(workdir, f'{role}.log').read_text(errors='replace')
        stacks = keep_logs(workdir, config.bag) if stuck else None
    finally:
        stop(processes)  # a no-op for processes that have ended
        shutil.rmtree(workdir, ignore_errors=True)
    result = outcome(config, processes, logs, culprit, interrupted, wall, timeout,
                     stuck=stuck, stacks=stacks)
    result.peak_rss_mb = peaks
    return result
