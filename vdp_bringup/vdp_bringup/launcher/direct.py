"""A run on the direct backend, in this process: the nodes of a composed run, without DDS.

`run(RunConfig(backend='direct'))` builds the composed graph's nodes (recorder, the
controllers, plant) on a vdp_plant.direct transport and delivers their messages until the
run ends: the bag of the same run over DDS, message for message, at the loop's own cost.
It leases a ROS domain like any run (the nodes' context makes a DDS participant, with no
peer to find), and its nodes' output goes to a log, as a composed process's does.
"""

import shutil
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

from rclpy.context import Context

from vdp_plant.direct import DirectTransport
from vdp_plant.protocol import run_nodes

from ..composed import graph
from .config import RunConfig
from .domains import domain_lease
from .executables import commands
from .output import output_to
from .params_file import write_params_files
from .prepare import prepare_bag_path, run_timeout
from .result import RunResult, outcome

# One direct run at a time in a process: its nodes' output is the process's (fds 1 and 2)
# while it runs.  A sweep runs them side by side on persistent graphs (persistent.py).
IN_PROCESS = threading.Lock()


def run_direct(config: RunConfig, interrupt: threading.Event | None = None,
               compiled: bool = False) -> RunResult:
    """Run `config` on the direct backend; a RunResult as launcher.run gives.  Setting
    `interrupt` before the run starts stops it as Ctrl-C would (a direct run of 5,001 steps
    takes a fraction of a second; Ctrl-C itself stops it at any step).  `compiled`: its
    steps computed by compiled twins where they apply, as a persistent graph's are in a
    large study (vdp_plant/compiled_steps.py)."""
    grid = config.validated()
    prepare_bag_path(config.bag, config.overwrite)
    timeout = run_timeout(config, grid)
    workdir = Path(tempfile.mkdtemp(prefix='vdp-direct-'))
    started = time.monotonic()
    try:
        argv = direct_command(config, workdir)
        log = workdir / 'composed.log'
        interrupted = interrupt is not None and interrupt.is_set()
        code = 130
        if not interrupted:
            with IN_PROCESS, domain_lease(config.domain_id) as domain_id, output_to(log):
                code = run_nodes(graph(argv), argv, context=Context(), cut_short=None,
                                 transport=DirectTransport(compiled),
                                 domain_id=int(domain_id))
        logs = {'composed': log.read_text(errors='replace') if log.exists() else ''}
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    culprit = 'composed' if code == 2 or code < 0 else None
    return outcome(config, {'composed': SimpleNamespace(returncode=code)}, logs, culprit,
                   code == 130, time.monotonic() - started, timeout)


def direct_command(config: RunConfig, workdir: Path) -> list[str]:
    """The composed graph's command line of `config`, its parameter files in `workdir`:
    what the direct backend builds its nodes from, as a persistent graph does."""
    config = replace(config, composed=True)
    return commands(config, write_params_files(workdir, config))['composed']
