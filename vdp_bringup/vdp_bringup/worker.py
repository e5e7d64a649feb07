"""A persistent graph: one process that runs a sweep's runs (episodes) one after the other,
each a composed graph, so that a run costs its loop and not the start of a process and
its imports (rclpy, rosbags, torch).

Each episode gets a new ROS context, new nodes and a new executor: nothing of one run
can leak into the next, and every bag is the bag of a fresh composed run.  The protocol
is one JSON line per episode on stdin, {"args": [the composed command line], "log":
path, "direct": whether on the direct backend (vdp_plant.direct), "bag": its path},
answered by one JSON line on stdout, {"exit_code": n, "metrics": {the bag's metrics}, or
why it has none}; the episode's own output goes to its log.  The metrics are read here,
where the bag was just written, so that a sweep's jobs read their bags side by side (in
the sweep's own process its threads would take turns).  End of input ends the worker.
An episode whose teardown hangs once its bag is whole is answered with
{"exit_code": n, "teardown": why}, and the worker ends (exit 3): its ROS state is not to
be trusted with another run.  Where that teardown holds the GIL, the worker ends with
exit 3 without an answer, and the bag tells how the run went.

`--workdir DIR` names the owner's folder of this worker (the runs' parameter files, the
episodes' log, this worker's stderr): the worker removes it once its input has ended or
an answer finds no reader, so that an owner killed in the middle of a run (a sweep, a
cluster worker) leaves no folder behind.

Once it has run `--compiled-after` episodes on the direct backend (COMPILED_AFTER), the
worker computes the lockstep steps of the paper's loop with compiled twins of the nodes'
own functions (vdp_plant/compiled_steps.py): the same bags, a run at about half the
cost, their compiling (~2 s a process) repaid in a large study.
"""

import argparse
import gc
import json
import os
import shutil
import sys

import yaml
from rclpy.context import Context

from vdp_plant.bag import bag_closed, bag_metadata
from vdp_plant.direct import DirectTransport
from vdp_plant.protocol import run_nodes
from vdp_plant.teardown import GRAPH_CUT_SHORT_EXIT, exit_now

from .analysis.runs import analyzed_or_problem
from .composed import graph
from .launcher.output import output_to
from .launcher.result import bag_outcome


def reply(replies, exit_code, **extra):
    replies.write(json.dumps({'exit_code': exit_code, **extra}) + '\n')
    replies.flush()


COMPILED_AFTER = 20  # direct episodes before the compiled steps: 40-110 ms less each, ~2 s once


def episode(request, replies, compiled=False):
    """Run one episode (on the direct backend, its steps `compiled` where they apply); its
    exit code as a composed process's would be."""
    def cut_short(code, why):  # the answer first: the run is done, only the graph is lost
        reply(replies, code, teardown=why)
        exit_now(GRAPH_CUT_SHORT_EXIT)
    with output_to(request['log']):
        try:
            return run_nodes(graph(request['args']), request['args'], context=Context(),
                             cut_short=cut_short, stuck_code=GRAPH_CUT_SHORT_EXIT,
                             transport=DirectTransport(compiled) if request.get('direct')
                             else None)
        except SystemExit as error:  # argparse refusing the command line
            return error.code if isinstance(error.code, int) else 2


def bag_metrics(request) -> dict:
    """{'metrics': the RunMetrics of the episode's bag as a dict, or why it cannot be
    analysed; 'outcome': bag_outcome of it, from the same read of its metadata, so that
    the graph's owner need not read it again}, or {} where there is no closed bag (none
    asked for, a run that never started)."""
    bag = request.get('bag')
    if not bag or not bag_closed(bag):
        return {}
    try:
        metadata = bag_metadata(bag)
    except (OSError, ValueError, yaml.YAMLError):  # each reader below says it its own way
        metadata = None
    analyzed = analyzed_or_problem(bag, metadata)
    return {'metrics': analyzed if isinstance(analyzed, str) else analyzed.metrics.to_dict(),
            **({'outcome': bag_outcome(bag, metadata)} if metadata is not None else {})}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='worker', description='A persistent graph.')
    parser.add_argument('--workdir', help="the owner's folder of this worker, removed "
                        'when the input ends or the owner has gone')
    parser.add_argument('--compiled-after', type=int, default=COMPILED_AFTER, metavar='N',
                        help='direct episodes before the compiled steps (default '
                        f'{COMPILED_AFTER})')
    args = parser.parse_args(argv)
    workdir = args.workdir
    replies = os.fdopen(os.dup(1), 'w', buffering=1)  # kept apart from episode output
    owner_gone = False  # an error of the worker's own keeps its traceback (worker.log)
    try:
        owner_gone = serve(replies, args.compiled_after)
    except BrokenPipeError:  # an answer found no reader
        owner_gone = True
    finally:
        if workdir and owner_gone:
            shutil.rmtree(workdir, ignore_errors=True)
    sys.exit(0)


def freeze_what_lasts():
    """Leave the worker's lasting objects (its imports, and numba's compiler once it has
    compiled) out of the garbage collector's full collections: with numba's 175,000
    objects, one took ~100 ms, ~5 ms a run of 5,000 steps on average; 0.8 ms frozen."""
    gc.collect()
    gc.freeze()


def serve(replies, compiled_after=COMPILED_AFTER) -> bool:
    """Answer episodes until the input ends (True) or one is interrupted (False: the
    owner, stopping, reads that episode's log)."""
    direct_runs, episodes = 0, 0
    try:
        for line in sys.stdin:
            request = json.loads(line)
            compiled = direct_runs >= compiled_after
            code = episode(request, replies, compiled=compiled)
            episodes += 1
            direct_runs += bool(request.get('direct'))
            if episodes == 1 or compiled and direct_runs == compiled_after + 1:
                freeze_what_lasts()
            reply(replies, code, **(bag_metrics(request) if code in (0, 1) else {}))
            if code == 130:  # interrupted: the sweep is being stopped
                return False
    except KeyboardInterrupt:  # between the nodes' own handling of it: still an answer
        reply(replies, 130)
        return False
    return True
