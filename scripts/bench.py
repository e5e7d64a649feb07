"""Benchmarks of vdp-control on this machine; each prints its figures.

  loop:  steps/s of a full 5000-step run (plant + controller + recorder), separate
         processes and composed; steps/s of a bare rclpy ping-pong with the same
         message types, QoS and executor (the ceiling of this stack); the ratio of
         each mode to its ceiling; each run's wall time and each process's peak memory.
  pidoc: PIDOC training iterations/s (5001 points, 6x30, float64), plain and
         compiled; the PIDOC controller's per-step control-law time (its compute_s)
         and whole callback, each as a ratio of FF's.
  sweep: the fixed cost of a run (fresh and on a persistent graph), the CPU of a fresh
         run's processes with the loop's one BLAS thread against OpenBLAS on every core,
         the sweep's parallel efficiency (runs with --jobs 2 against one at a time)
         and the analysis throughput (bags/s).
  cluster: runs/s on a local Dask cluster of 2 workers against 1, the client's overhead
         per task, the tables' analysis in bags/s, and with --monte-carlo a 1,000-run
         Monte Carlo study with its report and its projection to N workers.
  bags:  the bag's chunk compression (zstd, lz4, none): the recorder's writer's cost per
         step against none (the writer before), bytes per step, the paper's 40
         bags' total size, and the analysis's bags/s on compressed bags against
         uncompressed ones.
  realtime: the loop on the wall clock, separate processes at 100 Hz, 1 and 5 kHz, with FF
         and C (Python) and with vdp_native's C controller (rcl), on the Python plant and on
         vdp_native's (the plant in C on rcl), on that plant with the loop pinned to one
         CPU and the recorder to the others (--loop-cpus), and under SCHED_FIFO 50 where it
         is permitted: p50/p99/max command latency,
         the share of late steps and the rate kept, each p99 as a ratio to the bare rclpy
         ping-pong's mean round trip; the native (rcl, C) ping-pong's beside it, and each
         rate's floor: the native ping-pong paced at the rate's tick (and under SCHED_FIFO),
         its p99 and its share of round trips longer than a tick, all in the same run.
  env:   steps/s of the gymnasium environment (vdp_gym), one env on one core, the case
         fixed and randomized per episode (noise, delay, limit), against the direct loop
         (closed_loop.simulate, FF) in the same run (target >= 30,000 steps/s).
  starts: each learned controller node's start (PIDOC, DPC, RL), from its process's start
         to its run info: its process's CPU and the wall time, and the CPU as a ratio of
         the FF node's, measured in the same run.
  discovery: how soon a probe of `vdp check-controller` finds the FF node it started
         (its run info), in sessions one after another, and how soon a probe that joins
         an FF node up for 4 s finds it (as `vdp switch` joins a running loop), with the
         loop's Fast DDS settings (share/vdp_plant/dds/fastdds.xml) against the same
         without their participant profile (Fast DDS's announcements); and
         `vdp check-controller ff`'s time.
  soak:  many short runs (fresh processes one and two at a time, and on persistent
         graphs): how many did not end cleanly, the processes' exit time after the last
         step, and where the stacks of any that hung are.  Not in the default set.

SIGTERM and Ctrl-C end the whole bench (exit 130), whatever stage it is in.
"""

import argparse
import contextlib
import json
import os
import re
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from unittest import mock

import psutil
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.config import check_rt_priority
from vdp_bringup.launcher.domains import domain_lease
from vdp_bringup.launcher.start import run_environment
from vdp_plant.errors import ParameterError
from vdp_plant.interrupts import interrupt_on
from vdp_plant.protocol import STEP_QOS, message_type
from vdp_plant.topics import COMMAND, STATE

STATE_TYPE = message_type(STATE)
COMMAND_TYPE = message_type(COMMAND)
WARMUP = 20


def ping_node(n_round_trips):
    """A ping node (JointState out, WrenchStamped in) that times `n_round_trips` exchanges
    after a warm-up; returns (node, publisher, message, counter, future of the seconds)."""
    ping = rclpy.create_node('bench_ping')
    state_pub = ping.create_publisher(STATE_TYPE, '/bench/state', STEP_QOS)
    state = STATE_TYPE(name=['x'], position=[0.0], velocity=[0.0])
    done = rclpy.task.Future()
    counter = {'n': 0, 't0': None}

    def on_command(msg):
        counter['n'] += 1
        if counter['n'] == WARMUP:
            counter['t0'] = time.perf_counter()
        if counter['n'] == WARMUP + n_round_trips:
            done.set_result(time.perf_counter() - counter['t0'])
            return
        state.position[0] = float(counter['n'])  # in place, as the plant writes its state
        state_pub.publish(state)
    ping.create_subscription(COMMAND_TYPE, '/bench/command', on_command, STEP_QOS)
    return ping, state_pub, state, counter, done


def ping_pong(n_round_trips, mode):
    """Round trips per second; `mode` 'composed' (one process) or 'separate'."""
    with domain_lease() as domain:
        os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # SIGTERM ends the bench
        child = None
        try:
            ping, state_pub, state, counter, done = ping_node(n_round_trips)
            executor = EventsExecutor()
            executor.add_node(ping)
            if mode == 'composed':
                executor.add_node(pong_node())
            else:
                child = subprocess.Popen([sys.executable, __file__, '--pong'])
            while state_pub.get_subscription_count() < 1:
                executor.spin_once(timeout_sec=0.01)
            # The first ping may be lost to discovery: resend until the first answer only,
            # so that exactly one exchange is ever in flight.
            while counter['n'] == 0:
                state_pub.publish(state)
                executor.spin_until_future_complete(done, timeout_sec=0.2)
            while not done.done():
                executor.spin_until_future_complete(done, timeout_sec=1.0)
            seconds = done.result()
        finally:
            if child:
                child.terminate()
                child.wait()
            rclpy.try_shutdown()
    return n_round_trips / seconds


def pong_node():
    """A node answering every state with a command, as a controller does."""
    node = rclpy.create_node('bench_pong')
    command_pub = node.create_publisher(COMMAND_TYPE, '/bench/command', STEP_QOS)
    reply = COMMAND_TYPE()
    node.create_subscription(STATE_TYPE, '/bench/state',
                             lambda msg: command_pub.publish(reply), STEP_QOS)
    return node


def pong_process():
    # main's SIGTERM handler ends it (KeyboardInterrupt): with rclpy's own handler too, its
    # shutdown raced the one below ('rcl_shutdown already called').
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = pong_node()
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # terminated by the ping side: the measurement is over
    finally:
        rclpy.try_shutdown()


def checked(result):
    """A run's result for a figure: an interrupted run ends the bench (SIGTERM, Ctrl-C), a
    failed one too, with its summary."""
    if result.status == 'interrupted':
        raise KeyboardInterrupt
    if not result.ok:
        raise SystemExit(f'bench: the run failed: {result.summary()}')
    return result


def plant_rate(log: str) -> float:
    """The steps/s a plant's log says it ran from step 0 (its line at the end of a run)."""
    return float(re.search(r'([0-9.]+) steps/s from step 0', log).group(1))


def loop_run(composed, steps):
    with tempfile.TemporaryDirectory() as folder:
        result = checked(run(RunConfig(bag=str(Path(folder, 'bag')), controller='c',
                                       dt=0.01, t_end=steps * 0.01, composed=composed)))
    return plant_rate(result.logs['composed' if composed else 'plant']), result


def controller_step_time(node_class, steps):
    """Mean wall seconds per state of a controller node called directly: (whole callback,
    messages and publishing included, with no subscriber; the control law alone, as the
    node's own compute_s counts it)."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = node_class()
        state = STATE_TYPE(name=['x'], position=[1.0], velocity=[0.0])
        started = time.perf_counter()
        for k in range(steps):
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(k * 10_000_000, 10**9)
            node.on_state(state)
        elapsed = time.perf_counter() - started
        compute = node.compute_s
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return elapsed / steps, compute / steps


def bench_pidoc(args):
    from vdp_controllers.ff_node import FeedforwardController
    from vdp_pidoc.pidoc_node import PidocController
    from vdp_pidoc.training import TrainConfig, train
    for compiled in (False, True):
        meta = train(TrainConfig(mu=1.0, lam=5.0, max_iter=300, compile=compiled)).metadata
        # From the first chunk's end on: compiling happens in the first chunk.
        (first, _, started), (last, _, ended) = meta['history'][0], meta['history'][-1]
        print(f"pidoc: training {(last - first) / (ended - started):.1f} iterations/s "
              f"{'compiled' if compiled else 'not compiled'} ({meta['iterations']} iterations, "
              f"{meta['evaluations']} loss evaluations, {meta['case']['n_points']} points, "
              f"6x30 float64, {meta['threads']} threads)")
    with domain_lease() as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        ff = [controller_step_time(FeedforwardController, args.steps)
              for _ in range(args.repeat)]
        pidoc = [controller_step_time(PidocController, args.steps)
                 for _ in range(args.repeat)]
    best = lambda runs, i: min(run[i] for run in runs)  # noqa: E731
    print(f'pidoc: per-step control law (compute_s) {best(pidoc, 1) * 1e6:.2f} us, FF '
          f'{best(ff, 1) * 1e6:.2f} us: ratio {best(pidoc, 1) / best(ff, 1):.2f} (target <= 1.5)')
    print(f'pidoc: whole callback with messages and publishing {best(pidoc, 0) * 1e6:.1f} us, '
          f'FF {best(ff, 0) * 1e6:.1f} us: ratio {best(pidoc, 0) / best(ff, 0):.2f} '
          '(PIDOC publishes /vdp/reference too)')


def timed_sweep(spec, out, scheduler=None, **options):
    """(wall s, index rows) of a sweep (`options`: jobs, fresh_processes), every run
    finished."""
    from vdp_bringup.sweep import sweep
    started = time.perf_counter()
    rows = sweep(spec, out, progress=False, scheduler=scheduler, **options)
    wall = time.perf_counter() - started
    assert all(r['status'] == 'finished' for r in rows), [r for r in rows if r['reason']]
    return wall, rows


def bench_sweep(args):
    from vdp_bringup.analysis.report import write_report
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec
    spec = SweepSpec(cases=[Case(1.0, 3.0), Case(1.0, 5.0)], controllers=['ff', 'fb'],
                     t_end=10.0)
    walls = {}
    with tempfile.TemporaryDirectory() as folder:
        for jobs in (1, 2):
            walls[jobs] = timed_sweep(spec, Path(folder, f'jobs{jobs}'), jobs=jobs)[0]
        started = time.perf_counter()
        count, _, _ = write_report(Path(folder, 'jobs1'), Path(folder, 'report'))
        analysis = time.perf_counter() - started
    n = len(spec.runs())
    print(f'sweep: {n} runs of 1001 steps: {walls[1]:.1f} s one at a time, {walls[2]:.1f} s '
          f'with --jobs 2: parallel efficiency {walls[1] / (2 * walls[2]):.2f}')
    print(f'sweep: analysis {count / analysis:.2f} bags/s ({count} bags with figures in '
          f'{analysis:.1f} s)')


# In a process of its own (Fast DDS reads its settings at a process's first participant):
# the seconds from each probe's start to the run info of the FF node it started.
DISCOVERY_CHILD = """
import json, sys, tempfile, time
from pathlib import Path
from vdp_bringup.conformance import Session, announced, controller_argv
folder, found = Path(tempfile.mkdtemp()), []
for k in range(int(sys.argv[1])):
    started = time.monotonic()
    session = Session(controller_argv('ff', ''), folder / f'{k}.log')
    session.wait_until(lambda: announced(session.probe), 10.0)
    found.append(time.monotonic() - started)
    session.close()
print(json.dumps(found))
"""


# A node that joins a running loop (`vdp switch`, `ros2 topic echo`): the FF node is up for
# 4 s (its first announcements over), then each probe, a participant of its own, times
# its start to the node's run info.
LATE_JOINER_CHILD = """
import json, sys, tempfile, time
from pathlib import Path
from vdp_bringup.conformance import ProbeSession, Session, announced, controller_argv
session = Session(controller_argv('ff', ''), Path(tempfile.mkdtemp()) / 'ff.log')
session.wait_until(lambda: announced(session.probe), 10.0)
time.sleep(4.0)
found = []
for k in range(int(sys.argv[1])):
    started = time.monotonic()
    late = ProbeSession(session.context.get_domain_id(), f'vdp_late_probe_{k}')
    late.wait_until(lambda: announced(late.probe), 10.0)
    found.append(time.monotonic() - started)
    late.close()
session.close()
print(json.dumps(found))
"""


def discovery_times(profile, sessions, child=DISCOVERY_CHILD):
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
    done = subprocess.run([sys.executable, '-c', child, str(sessions)], env=env,
                          capture_output=True, text=True, timeout=60 * sessions, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def bench_discovery(args):
    """A probe's participant, then the node's: how soon the probe has the node's run info;
    and a probe that joins a node up for 4 s."""
    from vdp_bringup.launcher.executables import dds_profiles
    loop_settings = Path(dds_profiles())
    sessions = 5 * args.repeat
    with tempfile.TemporaryDirectory() as folder:
        without = Path(folder, 'without-participant.xml')  # the same file, less that profile
        without.write_text(re.sub(r'<participant .*?</participant>', '',
                                  loop_settings.read_text(), flags=re.S))
        for case, child in (('a probe, then the node it starts', DISCOVERY_CHILD),
                            ('a probe joining the node up for 4 s', LATE_JOINER_CHILD)):
            for name, profile in (("Fast DDS's announcements", without),
                                  ('the loop\'s settings', loop_settings)):
                found = discovery_times(profile, sessions, child)
                late = sum(seconds > 1.0 for seconds in found)
                print(f'discovery, {case}, {name}: found in {statistics.median(found):.2f} s '
                      f'(median of {sessions}, max {max(found):.2f} s), {late} of {sessions} '
                      f'over 1 s')
    walls = []
    for _ in range(args.repeat):
        started = time.monotonic()
        subprocess.run([str(Path(__file__).with_name('vdp')), 'check-controller', 'ff'],
                       capture_output=True, check=True, timeout=300)
        walls.append(time.monotonic() - started)
    print(f'discovery: vdp check-controller ff {min(walls):.1f} s (best of {args.repeat}; '
          f'{max(walls):.1f} s the slowest)')


def node_start(name):
    """(CPU s, wall s) of the controller `name`'s process, from its start to its run info
    (as `vdp check-controller` starts it, a probe in a ROS domain of its own)."""
    from vdp_bringup.conformance import Session, announced, controller_argv
    with tempfile.TemporaryDirectory() as folder:
        started = time.monotonic()
        session = Session(controller_argv(name, ''), Path(folder, 'node.log'))
        try:
            if not session.wait_until(lambda: announced(session.probe), 60.0):
                raise RuntimeError(f'starts: the {name} node sent no run info in 60 s')
            wall = time.monotonic() - started
            cpu = psutil.Process(session.proc.pid).cpu_times()
        finally:
            session.close()
    return cpu.user + cpu.system, wall


def bench_starts(args):
    from vdp_bringup.launcher.executables import DDS_PROFILES_VARIABLE, dds_profiles
    os.environ.setdefault(DDS_PROFILES_VARIABLE, dds_profiles())  # as check-controller's
    names = ('ff', 'pidoc', 'dpc', 'rl')
    runs = {name: [] for name in names}
    for _ in range(args.repeat):  # interleaved: a slow spell of the machine hits them all
        for name in names:
            runs[name].append(node_start(name))
    ff_cpu = min(cpu for cpu, _ in runs['ff'])
    for name in names:
        cpu, wall = (min(run[i] for run in runs[name]) for i in (0, 1))
        print(f'starts: the {name} node, its process to its run info: {cpu:.2f} s CPU, '
              f'{wall:.2f} s wall (best of {args.repeat}): CPU {cpu / ff_cpu:.2f} of FF\'s')


def bench_fixed_cost(args):
    """The per-run fixed cost: the wall time of a 2-step run, fresh or on a persistent graph."""
    from vdp_bringup.launcher.persistent import GraphWorker
    worker = GraphWorker()
    costs = {}
    with tempfile.TemporaryDirectory() as folder:
        configs = {'fresh, separate': False, 'fresh, composed': True, 'persistent graph': None}
        for name, composed in configs.items():
            walls = []
            for i in range(args.repeat + 1):  # the first run on a worker starts it
                config = RunConfig(bag=str(Path(folder, f'{len(costs)}-{i}')), controller='ff',
                                   t_end=0.02, composed=bool(composed))
                result = checked(worker.run(config) if composed is None else run(config))
                walls.append(result.wall_s)
            costs[name] = min(walls[1:])
        cpu = run_cpu_by_blas_threads(folder, args.repeat)
    worker.close()
    for name, wall in costs.items():
        print(f'fixed cost of a run (2 steps), {name}: {wall:.3f} s '
              f'({wall / costs["fresh, separate"]:.2f} of fresh, separate)')
    loop, every_core = cpu['1'], cpu[str(os.cpu_count())]
    print(f'CPU of a fresh separate run\'s processes (2 steps): {loop:.2f} s with the loop\'s '
          f'one BLAS thread, {every_core:.2f} s with OpenBLAS on every core '
          f'(ratio {loop / every_core:.2f})')


def run_cpu_by_blas_threads(folder, repeat):
    """{OPENBLAS_NUM_THREADS: the least CPU (user + sys) a fresh separate 2-step FF run's
    processes took}, the loop's setting (1) and one thread a core, interleaved."""
    from vdp_bringup.launcher.executables import BLAS_THREADS_VARIABLE
    settings = ('1', str(os.cpu_count()))
    cpu = {setting: [] for setting in settings}
    for i in range(repeat):
        for setting in settings:  # as a user's value, which the run keeps
            with mock.patch.dict(os.environ, {BLAS_THREADS_VARIABLE: setting}):
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                checked(run(RunConfig(bag=str(Path(folder, f'blas{setting}-{i}')),
                                      controller='ff', t_end=0.02)))
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[setting].append(after.ru_utime - before.ru_utime
                                + after.ru_stime - before.ru_stime)
    return {setting: min(values) for setting, values in cpu.items()}


def bench_paper_sweep(args):
    """runs/s of the paper's 40 runs with --jobs 2, fresh processes against the graphs."""
    from vdp_bringup.study import paper_cases
    from vdp_bringup.sweep import SweepSpec
    walls = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, fresh in (('fresh processes', True), ('persistent graphs', False)):
            walls[name] = timed_sweep(SweepSpec(cases=paper_cases()), Path(folder, name),
                                      jobs=2, fresh_processes=fresh)[0]
    for name, wall in walls.items():
        print(f"paper sweep (40 runs, --jobs 2), {name}: {wall:.1f} s, {40 / wall:.2f} runs/s "
              f"({walls['fresh processes'] / wall:.2f}x fresh processes)")


@contextlib.contextmanager
def local_cluster(workers, tls=False):
    """The address of a Dask cluster on this host: a scheduler, `workers` worker
    processes of one thread each, every worker's graph started by a first run; with
    `tls`, every connection over mutual TLS with a new `vdp cluster-certs` set."""
    import dask
    from distributed import LocalCluster
    from distributed.security import Security

    from vdp_bringup.cluster_tls import dask_tls_settings, write_certs
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec
    with tempfile.TemporaryDirectory() as folder, contextlib.ExitStack() as stack:
        if tls:
            write_certs(Path(folder, 'certs'), [])
            stack.enter_context(dask.config.set(dask_tls_settings(Path(folder, 'certs'))))
        cluster = stack.enter_context(LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            protocol='tls://' if tls else None, security=Security() if tls else None))
        warm = SweepSpec(cases=[Case(1.0, lam) for lam in range(1, 2 * workers + 1)],
                         controllers=['ff'], t_end=0.02)
        timed_sweep(warm, Path(folder, 'warm'), cluster.scheduler_address)
        yield cluster.scheduler_address


def lone_run_costs(repeat):
    """(the loop alone, the whole episode) in s of a C run of the Monte Carlo study's case
    on a persistent graph, alone on this host: best of `repeat`, after a first run."""
    from vdp_bringup.launcher.persistent import GraphWorker
    worker, loops, episodes = GraphWorker(), [], []
    try:
        with tempfile.TemporaryDirectory() as folder:
            for i in range(repeat + 1):
                result = checked(worker.run(RunConfig(
                    bag=str(Path(folder, str(i))), controller='c', noise_std=0.05,
                    noise_seed=i, composed=True)))
                loops.append(result.steps / plant_rate(result.logs['composed']))
                episodes.append(result.wall_s)
    finally:
        worker.close()
    return min(loops[1:]), min(episodes[1:])


def bench_cluster(args):
    """Runs/s on 2 local workers against 1; the client's overhead per task; the tables'
    analysis in bags/s; a 1,000-run Monte Carlo study and its report."""
    from vdp_bringup.analysis.loading import load_runs
    from vdp_bringup.analysis.report import write_report
    from vdp_bringup.analysis.tables import table_rows
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec
    spec = SweepSpec(cases=[Case(mu, 5.0) for mu in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)],
                     controllers=['ff', 'c'], t_end=10.0)  # 12 runs of 1001 steps
    tiny = SweepSpec(cases=[Case(1.0, lam) for lam in range(1, 21)], controllers=['ff'],
                     t_end=0.02)  # 20 runs of 2 steps
    rates, overhead = {}, []
    with tempfile.TemporaryDirectory() as folder:
        for workers in (1, 2):
            with local_cluster(workers) as address:
                best = min(timed_sweep(spec, Path(folder, f'w{workers}-{i}'), address)[0]
                           for i in range(args.repeat))
                rates[workers] = len(spec.runs()) / best
                if workers == 1:
                    for i in range(args.repeat):
                        wall, rows = timed_sweep(tiny, Path(folder, f'tiny{i}'), address)
                        overhead.append(wall / len(rows) - sum(
                            float(r['wall_s']) for r in rows) / len(rows))
        print(f'cluster: {rates[1]:.2f} runs/s on 1 worker, {rates[2]:.2f} on 2: '
              f'{rates[2] / rates[1]:.2f}x (target >= 1.8; 12 runs of 1001 steps)')
        print(f'cluster: client overhead {min(overhead) * 1e3:.0f} ms per task (target <= 50; '
              f'the wall of 20 two-step runs on 1 worker less their runs)')
        with local_cluster(2, tls=True) as address:
            assert address.startswith('tls://'), address
            best = min(timed_sweep(spec, Path(folder, f'tls-{i}'), address)[0]
                       for i in range(args.repeat))
        print(f'cluster: over TLS {len(spec.runs()) / best:.2f} runs/s on 2 workers, tcp '
              f'{rates[2]:.2f}: {len(spec.runs()) / best / rates[2]:.2f} (target >= 0.9)')
        reading = []
        for _ in range(args.repeat):
            started = time.perf_counter()
            runs, _ = load_runs(Path(folder, 'w1-0'), jobs=2)
            table_rows(runs)
            reading.append(len(runs) / (time.perf_counter() - started))
        print(f'cluster: analysis for the tables {max(reading):.1f} bags/s with 2 processes '
              f'(target >= 20; 12 bags of 1001 steps)')
    if not args.monte_carlo:
        return
    study = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff', 'c'],
                      vary={'noise_std': ['0.05'], 'noise_seed': list(range(500))})
    with local_cluster(2) as address, tempfile.TemporaryDirectory() as folder:
        wall, rows = timed_sweep(study, Path(folder, 'runs'), address)
        started = time.perf_counter()
        runs, _ = load_runs(Path(folder, 'runs'), jobs=2)
        table_rows(runs)
        tables = len(runs) / (time.perf_counter() - started)
        started = time.perf_counter()
        count, _, _ = write_report(Path(folder, 'runs'), Path(folder, 'report'), jobs=2)
        analysis = time.perf_counter() - started
        print((Path(folder, 'report', 'distribution.csv')).read_text().strip())
    per_run = sum(float(r['wall_s']) for r in rows) / len(rows)
    print(f'monte carlo: {len(rows)} runs (FF and C, noise std 0.05, seeds 0-499) in '
          f'{wall:.0f} s on 2 local workers, report in {analysis:.0f} s ({count} bags); '
          f'analysis for the tables {tables:.1f} bags/s with 2 processes (5001 steps)')
    loop, episode = lone_run_costs(args.repeat)
    study = wall * 2 / len(rows)
    print(f"monte carlo: {study:.3f} s a run a worker; the runs' own episodes {per_run:.3f} s "
          f'({study / per_run:.2f}, target <= 1.1); a lone run on a graph {episode:.3f} s, '
          f'its loop alone {loop:.3f} s ({study / loop:.2f} of the loop)')
    for workers in (2, 8, 32, 128):
        projected = len(rows) * max(per_run / workers, min(overhead))
        print(f'monte carlo: on {workers} workers ~{projected:.0f} s '
              f'({per_run:.2f} s a run, the client {min(overhead) * 1e3:.0f} ms a task)')


def timed_writes(topics, write, steps, writer_for, repeat):
    """Best of `repeat` wall seconds per step of `write(writer)` into a new bag with
    `writer_for(path)` and the `topics` ((topic, msgtype)), closing it included."""
    from vdp_plant.bag import offered_qos
    qos = offered_qos('keep_all', 0, 'reliable', 'volatile')
    best = float('inf')
    with tempfile.TemporaryDirectory() as folder:
        for i in range(repeat):
            writer = writer_for(Path(folder, str(i)))
            started = time.perf_counter()
            for topic, msgtype in topics:
                writer.add_topic(topic, msgtype, qos)
            write(writer)
            writer.close()
            best = min(best, (time.perf_counter() - started) / steps)
    return best


def writer_cost_per_step(messages, steps, writer_for, repeat):
    """timed_writes of a run's `messages` ((topic, msgtype, time, raw)), one at a time."""
    def write(writer):
        for topic, _, time_ns, raw in messages:
            writer.write(topic, time_ns, raw)
    return timed_writes(dict.fromkeys((m[0], m[1]) for m in messages), write, steps,
                        writer_for, repeat)


def bench_bags(args):
    """The chunk compression: the writer's cost and bytes per step, the paper's 40 bags'
    size, and the analysis's bags/s, zstd (the default) against lz4 and none."""
    from rosbags.rosbag2 import Reader

    from vdp_bringup.analysis.loading import load_runs
    from vdp_bringup.analysis.tables import table_rows
    from vdp_bringup.study import paper_cases
    from vdp_bringup.sweep import SweepSpec
    from vdp_plant.bag import BagWriter
    from vdp_plant.bag_storage import COMPRESSIONS
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder, 'c')
        checked(run(RunConfig(bag=str(bag), controller='c', t_end=args.steps * 0.01,
                              composed=True, compression='none')))
        with Reader(bag) as reader:
            messages = [(c.topic, c.msgtype, t, raw) for c, t, raw in reader.messages()]
        steps = args.steps + 1
        costs = {compression: writer_cost_per_step(
            messages, steps, partial(BagWriter, compression=compression), args.repeat)
            for compression in COMPRESSIONS}
        for compression, cost in costs.items():  # none: the writer before compression
            print(f"bags: the recorder's writer per step ({len(messages)} messages of a C run, "
                  f"{steps} steps), {compression}: {cost * 1e6:.1f} us "
                  f"({cost / costs['none']:.2f} of none)")
        sizes, rates = {}, {}
        for compression in ('zstd', 'none'):
            out = Path(folder, compression)
            spec = SweepSpec(cases=paper_cases(), compression=compression)
            rows = timed_sweep(spec, out, jobs=2)[1]
            files = list(out.glob('*/*.mcap'))
            sizes[compression] = sum(f.stat().st_size for f in files)
            per_step = sizes[compression] / sum(int(r['steps']) for r in rows)
            print(f"bags: the paper's {len(files)} bags, {compression}: "
                  f'{sizes[compression] / 1e6:.1f} MB, {per_step:.0f} bytes a step')
            reading = []
            for _ in range(args.repeat):
                started = time.perf_counter()
                runs, _ = load_runs(out, jobs=2)
                table_rows(runs)
                reading.append(len(runs) / (time.perf_counter() - started))
            rates[compression] = max(reading)
        print(f"bags: zstd makes the paper's bags {sizes['none'] / sizes['zstd']:.2f}x smaller")
        print(f"bags: analysis for the tables, 2 processes: zstd {rates['zstd']:.1f} bags/s, "
              f"none {rates['none']:.1f}: {rates['zstd'] / rates['none']:.2f} (target >= 0.8)")


LOG_TIME = re.compile(r'\[INFO\] \[(\d+\.\d+)\] \[plant\]: finished:')


def exit_after_last_step(result, ended):
    """Seconds from the plant's last step (its 'finished:' log line, on the system clock)
    to the end of the run's processes; None where the plant did not finish."""
    found = LOG_TIME.findall(result.logs.get('plant') or result.logs.get('composed', ''))
    return ended - float(found[-1]) if found else None


def soak_runs(count, jobs, folder, graphs=None):
    """`count` runs of 0.5 s of C, `jobs` at a time, fresh processes or on `graphs` (a
    GraphPool); returns (results, exit times after the last step)."""
    def one(i):
        config = RunConfig(bag=str(Path(folder, f'run{i}')), controller='c', t_end=0.5)
        result = graphs.run(config) if graphs else run(config)
        ended = time.time()
        if result.status == 'interrupted':
            raise KeyboardInterrupt
        shutil.rmtree(config.bag, ignore_errors=True)  # the logs folder of a hang stays
        return result, exit_after_last_step(result, ended)
    with ThreadPoolExecutor(jobs) as pool:
        done = list(pool.map(one, range(count)))
    return [r for r, _ in done], [t for _, t in done if t is not None]


def bench_soak(args):
    """Short runs one after another: every one must end cleanly (no process stopped, no
    warning), and quickly after its last step."""
    folder = Path(tempfile.mkdtemp(prefix='vdp-soak-'))
    stages = [('fresh processes, one at a time', args.soak_fresh, 1, False),
              ('fresh processes, two at a time', args.soak_fresh, 2, False),
              ('persistent graphs, two at a time', args.soak_persistent, 2, True)]
    unclean = 0
    try:  # an interrupted soak leaves its folder only for runs that hung
        for stage, (name, count, jobs, persistent) in enumerate(stages):
            (folder / f'stage{stage}').mkdir()
            unclean += soak_stage(name, count, jobs, persistent, folder / f'stage{stage}')
    finally:
        if unclean:
            print(f'soak: the logs and stacks of the runs that hung are in {folder}')
        else:
            shutil.rmtree(folder, ignore_errors=True)


def soak_stage(name, count, jobs, persistent, folder):
    """One stage of the soak, its lines printed; how many of its runs did not end cleanly."""
    from vdp_bringup.launcher.persistent import GraphPool
    graphs = GraphPool(jobs) if persistent else None
    print(f'soak: {name}: {count} runs', file=sys.stderr, flush=True)
    started = time.perf_counter()
    try:
        results, exits = soak_runs(count, jobs, folder, graphs)
    finally:
        if graphs:
            graphs.close()
    wall = time.perf_counter() - started
    unclean = [r for r in results if not r.ok or r.warnings or r.stacks]
    cut = [line.split(']: ', 1)[-1] for r in results for log in r.logs.values()
           for line in log.splitlines() if 'teardown cut short' in line]
    exits.sort()
    p99 = exits[min(len(exits) - 1, int(0.99 * len(exits)))] if exits else float('nan')
    print(f'soak: {name}: {len(unclean)} of {len(results)} runs did not end cleanly '
          f'({wall:.0f} s); exit after the last step median '
          f'{statistics.median(exits) if exits else float("nan"):.2f} s, p99 {p99:.2f} s, '
          f'max {max(exits, default=float("nan")):.2f} s')
    for result in unclean[:5]:
        print(f'soak:   {result.summary()}')
    if cut:  # ended cleanly all the same: the node's own bound ended its teardown
        print(f'soak:   {len(cut)} teardowns cut short by their bound, e.g. {cut[0]}')
    return len(unclean)


def native_executable(name):
    """An executable of vdp_native (rcl, C), or None where it is not built."""
    from vdp_bringup.launcher.executables import executable
    from vdp_plant.errors import RunError
    try:
        return executable('vdp_native', name)
    except RunError:
        return None


@dataclass(frozen=True)
class RoundTrips:
    """What vdp_native's `pingpong ping` prints: its round trips' figures in seconds, and
    the share longer than the period (a wall-clock loop's late steps; 0 unpaced)."""
    mean_s: float
    p50_s: float
    p99_s: float
    max_s: float
    late_share: float


def native_round_trips(pingpong, n_round_trips, period_s=0.0, rt_priority=0):
    """vdp_native's `pingpong` (the same messages and QoS as ping_pong, and the loop's
    environment), separate processes: back to back, or one state every `period_s` (the
    floor of a wall-clock loop at that tick: two processes, no executor, no recorder),
    under SCHED_FIFO at `rt_priority` (0: none) as the loop's processes run."""
    chrt = ['chrt', '-f', str(rt_priority)] if rt_priority else []
    with domain_lease() as domain:
        env = run_environment(domain)  # the loop's: its Fast DDS settings included
        pong = subprocess.Popen([*chrt, pingpong, 'pong'], env=env)
        try:
            out = subprocess.run([*chrt, pingpong, 'ping', str(n_round_trips), repr(period_s)],
                                 env=env, check=True, capture_output=True, text=True,
                                 timeout=120).stdout
        finally:
            pong.terminate()
            pong.wait()
    return RoundTrips(*map(float, out.split()))


def wall_clock_run(dt, t_end, controller, real_time_factor=1.0, plant='python',
                   rt_priority=0, loop_cpus=''):
    """The result of a run on the wall clock, separate processes, with `controller` (a
    built-in's name, or the command of an external node), `plant`, SCHED_FIFO at
    `rt_priority` (0: none) and the loop pinned to `loop_cpus` ('': none).  A failed run is
    a figure here (a loop that cannot hold the rate may end so), not the bench's end; an
    interrupted one ends it."""
    chosen = dict(controller='external', controller_cmd=controller) if '/' in controller \
        else dict(controller=controller)
    with tempfile.TemporaryDirectory() as folder:
        result = run(RunConfig(bag=str(Path(folder, 'bag')), dt=dt, t_end=t_end, clock='wall',
                               real_time_factor=real_time_factor, plant=plant,
                               rt_priority=rt_priority, loop_cpus=loop_cpus, **chosen))
    if result.status == 'interrupted':
        raise KeyboardInterrupt
    return result


def timing_line(timing, round_trip, floor):
    """A loop's figures, its p99 against the rclpy round trip and against its floor (the
    paced native ping-pong at its tick and priority; None where vdp_native is not built)."""
    line = (f"latency p50 {timing['latency_p50_s'] * 1e3:.3f} ms, p99 "
            f"{timing['latency_p99_s'] * 1e3:.3f} ms, max {timing['latency_max_s'] * 1e3:.3f} "
            f"ms; late {timing['late_share']:.2%} of {timing['timed_steps']} steps; rate kept "
            f"{timing['pace']:.0%}; p99 / rclpy round trip "
            f"{timing['latency_p99_s'] / round_trip:.2f}")
    if floor is not None:
        line += (f"; p99 / floor's {timing['latency_p99_s'] / floor.p99_s:.2f}, floor late "
                 f"{floor.late_share:.2%}")
    return line


RT_PRIORITY = 50  # the SCHED_FIFO rows' priority, as docs/real-time.md's study runs them
# (name, dt, t_end, real-time factor): 5 kHz is dt 1 ms at five times real time, 25,000
# steps in 5 s.
RATES = (('100 Hz', 0.01, 20.0, 1.0), ('1 kHz', 0.001, 5.0, 1.0), ('5 kHz', 0.001, 25.0, 5.0))
FLOOR_S = 5.0  # of paced round trips, for each rate's floor


def loop_floors(pingpong, priorities, repeat):
    """{(rate, priority): the paced native ping-pong's RoundTrips at the rate's tick}, best
    of `repeat` by p99, each printed."""
    floors = {}
    for priority in priorities:
        for rate, dt, _, factor in RATES:
            tick = dt / factor
            floors[rate, priority] = floor = min(
                (native_round_trips(pingpong, round(FLOOR_S / tick), tick, priority)
                 for _ in range(repeat)), key=lambda trips: trips.p99_s)
            under = f', SCHED_FIFO {priority}' if priority else ''
            print(f'floor {rate}{under}: the native ping-pong paced at {tick * 1e3:g} ms: '
                  f'p50 {floor.p50_s * 1e3:.3f} ms, p99 {floor.p99_s * 1e3:.3f} ms, max '
                  f'{floor.max_s * 1e3:.3f} ms; {floor.late_share:.2%} of round trips longer '
                  'than the tick')
    return floors


def bench_realtime(args):
    print(f'# wall-clock loop: separate processes, best of {args.repeat} by p99 latency, '
          f'{os.cpu_count()} CPUs')
    round_trip = 1.0 / max(ping_pong(args.steps, 'separate') for _ in range(args.repeat))
    print(f'baseline: bare rclpy ping-pong mean round trip {round_trip * 1e3:.3f} ms')
    # (what runs, the controller, the plant, the SCHED_FIFO priority, the loop's CPUs)
    loops = [('FF (Python)', 'ff', 'python', 0, ''), ('C (Python)', 'c', 'python', 0, '')]
    pingpong, native_controller = (native_executable(name)
                                   for name in ('pingpong', 'native_controller'))
    floors = {}
    if pingpong is None:
        print('baseline: native ping-pong and floors not measured: vdp_native is not built')
    else:
        native = min(native_round_trips(pingpong, args.steps).mean_s
                     for _ in range(args.repeat))
        print(f'baseline: bare native (rcl, C) ping-pong mean round trip {native * 1e3:.3f}'
              f' ms, {native / round_trip:.2f} of rclpy\'s')
        loops += [('C (native, rcl)', native_controller, 'python', 0, ''),
                  ('FF (Python), native plant', 'ff', 'native', 0, ''),
                  ('C (native, rcl), native plant', native_controller, 'native', 0, '')]
        cpus = sorted(os.sched_getaffinity(0))
        if len(cpus) > 1:  # the loop on the last CPU, the recorder on the others
            pinned = f'loop on CPU {cpus[-1]}'
            loops += [(f'FF (Python), native plant, {pinned}', 'ff', 'native', 0,
                       str(cpus[-1])),
                      (f'C (native, rcl), native plant, {pinned}', native_controller, 'native',
                       0, str(cpus[-1]))]
        priorities = [0]
        try:
            check_rt_priority(RT_PRIORITY)
            priorities.append(RT_PRIORITY)
            loops += [(f'FF (Python), native plant, SCHED_FIFO {RT_PRIORITY}', 'ff', 'native',
                       RT_PRIORITY, ''),
                      (f'C (native, rcl), native plant, SCHED_FIFO {RT_PRIORITY}',
                       native_controller, 'native', RT_PRIORITY, '')]
        except ParameterError as refusal:
            print(f'SCHED_FIFO rows not measured: {refusal}')
        floors = loop_floors(pingpong, priorities, args.repeat)
    for name, command, plant, priority, loop_cpus in loops:
        for rate, dt, t_end, factor in RATES:
            results = [wall_clock_run(dt, t_end, command, factor, plant, priority, loop_cpus)
                       for _ in range(args.repeat)]
            failed = [result for result in results if not result.ok]
            said = f'; {len(failed)} of {len(results)} runs failed ({failed[-1].reason})' \
                if failed else ''
            timings = [result.timing for result in results if result.ok]
            if not timings:
                print(f'{name} {rate}: every run failed ({failed[-1].reason})')
                continue
            best = min(timings, key=lambda summary: summary['latency_p99_s'])
            print(f'{name} {rate}: '
                  f'{timing_line(best, round_trip, floors.get((rate, priority)))}{said}')


def env_steps_per_s(env, steps):
    import numpy as np
    env.reset(seed=0)
    action = np.array([1.0])
    started = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return steps / (time.perf_counter() - started)


def bench_env(args):
    from vdp_controllers.laws import feedforward_force
    from vdp_gym import ForcedVanDerPolEnv, Randomization
    from vdp_plant.closed_loop import simulate
    from vdp_plant.timebase import time_grid
    grid = time_grid(0.01, args.steps * 0.01)
    print(f'# gymnasium environment, {args.steps} steps an episode, best of {args.repeat}, '
          'one env, one core')

    def direct():
        started = time.perf_counter()
        simulate(lambda t, x, v: feedforward_force(t, 5.0, 1.0), grid, 1.0)
        return args.steps / (time.perf_counter() - started)
    baseline = max(direct() for _ in range(args.repeat))
    print(f'env: direct loop (closed_loop.simulate, FF) {baseline:,.0f} steps/s')
    for name, randomize in (('fixed case', None), ('randomized', Randomization())):
        env = ForcedVanDerPolEnv(randomize=randomize, t_end=args.steps * 0.01)
        rate = max(env_steps_per_s(env, args.steps) for _ in range(args.repeat))
        print(f'env: {name} {rate:,.0f} steps/s, {rate / baseline:.2f} of the direct loop '
              '(target >= 30,000 steps/s)')


def block_writer_cost_per_step(messages, steps, repeat):
    """writer_cost_per_step with BagWriter.write_block, as the direct backend writes: each
    topic's runs of one message size at once (the arrays made before the clock starts)."""
    from itertools import groupby

    import numpy as np

    from vdp_plant.bag import BagWriter
    topics = dict.fromkeys((m[0], m[1]) for m in messages)
    blocks = []
    for topic, _ in topics:
        mine = [m for m in messages if m[0] == topic]
        for _, same in groupby(mine, key=lambda m: len(m[3])):
            same = list(same)
            blocks.append((topic, np.array([m[2] for m in same], dtype=np.int64),
                           np.frombuffer(b''.join(m[3] for m in same), np.uint8).reshape(
                               len(same), -1)))

    def write(writer):
        for topic, times_ns, payloads in blocks:
            writer.write_block(topic, times_ns, payloads)
    return timed_writes(topics, write, steps, BagWriter, repeat)


def direct_writer(steps, repeat):
    """The bag writer's cost a step of a C run with noise (5 messages a step), one message
    at a time (as the recorder node writes) and in blocks (as the direct backend does)."""
    from rosbags.rosbag2 import Reader

    from vdp_plant.bag import BagWriter
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder, 'c')
        checked(run(RunConfig(bag=str(bag), controller='c', t_end=steps * 0.01,
                              noise_std=0.05, backend='direct')))
        with Reader(bag) as reader:
            messages = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()
                        if c.topic not in ('/vdp/run_info', '/vdp/run_status')]
    single = writer_cost_per_step(messages, steps + 1, BagWriter, repeat)
    block = block_writer_cost_per_step(messages, steps + 1, repeat)
    print(f'direct: the bag writer a step (C with noise, {len(messages)} messages, zstd, '
          f'closing included): {single * 1e6:.1f} us a message at a time, '
          f'{block * 1e6:.1f} us in blocks ({single / block:.1f}x)')


def direct_against_dds(controller, steps, repeat):
    """(direct steps/s, DDS composed steps/s, the law's share of the direct loop) of a
    lockstep run of `controller`, best of `repeat` each, from the plant's own count."""
    from vdp_plant.bag import custom_data
    rates, share = {}, 0.0
    with tempfile.TemporaryDirectory() as folder:
        for backend in ('direct', 'dds'):
            for i in range(repeat):
                bag = Path(folder, f'{backend}{i}')
                result = checked(run(RunConfig(bag=str(bag), controller=controller,
                                               t_end=steps * 0.01, composed=True,
                                               backend=backend)))
                rate = plant_rate(result.logs['composed'])
                if rate > rates.get(backend, 0.0):
                    rates[backend] = rate
                    if backend == 'direct':
                        stats = custom_data(bag)
                        share = stats['vdp.stats.controller']['compute_s'] / \
                            stats['vdp.stats.plant']['loop_wall_s']
    return rates['direct'], rates['dds'], share


def compiled_rate(controller, steps, repeat):
    """(steps/s of a direct lockstep run of `controller` with its steps compiled, as a
    large study's graphs compute them (vdp_plant/compiled_steps.py), best of `repeat`
    after a first run that compiles them; the compiling's wall s)."""
    from vdp_bringup.launcher.direct import run_direct
    rates, compile_s = [], 0.0
    with tempfile.TemporaryDirectory() as folder:
        for i in range(repeat + 1):
            config = RunConfig(bag=str(Path(folder, f'{i}')), controller=controller,
                               t_end=steps * 0.01, noise_std=0.05, backend='direct')
            started = time.perf_counter()
            result = checked(run_direct(config, compiled=True))
            if i == 0:
                compile_s = time.perf_counter() - started
                continue
            rates.append(plant_rate(result.logs['composed']))
    return max(rates), compile_s


def monte_carlo_spec(runs, backend):
    """The Monte Carlo study of the direct bench: `runs` runs of C (5001 steps, noise std
    0.05, seeds 0..runs-1) on `backend`."""
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec
    return SweepSpec(cases=[Case(1.0, 5.0)], controllers=['c'], backend=backend,
                     vary={'noise_std': ['0.05'], 'noise_seed': list(range(runs))})


def monte_carlo(runs, backend, folder):
    """(sweep wall s, report wall s) of monte_carlo_spec(runs, backend) with --jobs 2, and
    its report."""
    from vdp_bringup.analysis.report import write_report
    wall, _ = timed_sweep(monte_carlo_spec(runs, backend), Path(folder, backend), jobs=2)
    started = time.perf_counter()
    write_report(Path(folder, backend), Path(folder, f'{backend}-report'), jobs=2)
    return wall, time.perf_counter() - started


def monte_carlo_on_cluster(runs, folder):
    """The sweep wall s of monte_carlo_spec(runs, 'direct') on 2 local Dask workers."""
    with local_cluster(2) as address:
        return timed_sweep(monte_carlo_spec(runs, 'direct'), Path(folder, 'cluster'),
                           address)[0]


def bench_direct(args):
    """The direct backend against the DDS loop: steps/s of FF, C and the MPC (composed
    over DDS, the faster of its two modes), the law's share, a lone run's wall, the bytes
    a run, and a Monte Carlo study both ways."""
    print(f'# direct backend against DDS (composed), {args.steps} steps, best of {args.repeat}')
    for controller in ('ff', 'c', 'mpc', 'ampc', 'dpc'):
        direct, dds, share = direct_against_dds(controller, args.steps, args.repeat)
        print(f'direct: {controller} {direct:,.0f} steps/s, DDS {dds:,.0f}: {direct / dds:.2f}x; '
              f'the law {share:.0%} of the direct loop')
    for controller in ('ff', 'c'):
        rate, compile_s = compiled_rate(controller, args.steps, args.repeat)
        print(f'direct: {controller} with noise, its steps compiled (a large study\'s graphs, '
              f'after their first 20 runs): {rate:,.0f} steps/s; compiled once in '
              f'{compile_s:.1f} s')
    direct_writer(args.steps, args.repeat)
    walls = []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(args.repeat + 1):  # the first imports what a run needs
            started = time.perf_counter()
            checked(run(RunConfig(bag=str(Path(folder, f'ff{i}')), controller='ff',
                                  t_end=50.0, backend='direct')))
            walls.append(time.perf_counter() - started)
        size = sum(f.stat().st_size for f in Path(folder, 'ff1').iterdir())
    print(f'direct: a lone FF run of 5001 steps, bag included, {min(walls[1:]):.3f} s after '
          f'the import (target <= 0.15); its bag {size / 1e3:.0f} kB')
    runs = 1000 if args.monte_carlo else 100
    with tempfile.TemporaryDirectory() as folder:
        took = {backend: monte_carlo(runs, backend, folder) for backend in ('direct', 'dds')}
        size = sum(f.stat().st_size for f in Path(folder, 'direct').glob('*/*'))
        cluster = monte_carlo_on_cluster(runs, folder)
    (direct, report), (dds, _) = took['direct'], took['dds']
    print(f'monte carlo: {runs} runs of C (5001 steps, noise seeds) with --jobs 2: direct '
          f'{direct:.0f} s, DDS {dds:.0f} s: {dds / direct:.2f}x (target for 1,000: <= 60 s); '
          f'its report {report:.0f} s (target for 1,000: <= 20 s); {size / runs / 1e3:.0f} kB '
          'a run')
    print(f'monte carlo: the same {runs} runs direct on 2 local Dask workers {cluster:.0f} s, '
          f'with --jobs 2 {direct:.0f} s (target for 1,000: <= 60 s)')


def main():
    # SIGTERM ends the bench as Ctrl-C does; neither cuts a bag's write in two.
    interrupt_on(signal.SIGTERM, signal.SIGINT)
    try:
        return benchmarks()
    except KeyboardInterrupt:
        print('bench: interrupted', file=sys.stderr)
        return 130


def benchmarks():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--repeat', type=int, default=3, help='best of N for every figure')
    parser.add_argument('--only', default='loop,pidoc,sweep,cluster,bags,realtime,env,direct,'
                        'discovery,starts',
                        help='comma-separated benchmarks to run (default all but soak)')
    parser.add_argument('--monte-carlo', action='store_true',
                        help='with cluster: also the 1,000-run study (~10 minutes here); '
                        'with direct: its study of 1,000 runs, not 100, both ways')
    parser.add_argument('--soak-fresh', type=int, default=100,
                        help='soak: runs with fresh processes, one and then two at a time')
    parser.add_argument('--soak-persistent', type=int, default=400,
                        help='soak: runs on persistent graphs')
    parser.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong:
        return pong_process()
    only = args.only.split(',')
    if 'soak' in only:
        bench_soak(args)
    if 'starts' in only:
        bench_starts(args)
    if 'discovery' in only:
        bench_discovery(args)
    if 'env' in only:
        bench_env(args)
    if 'direct' in only:
        bench_direct(args)
    if 'realtime' in only:
        bench_realtime(args)
    if 'bags' in only:
        bench_bags(args)
    if 'pidoc' in only:
        bench_pidoc(args)
    if 'cluster' in only:
        bench_cluster(args)
    if 'sweep' in only:
        bench_fixed_cost(args)
        bench_paper_sweep(args)
        bench_sweep(args)
    if 'loop' not in only:
        return 0
    print(f'# lockstep loop benchmark, {args.steps} steps, best of {args.repeat}, '
          f'{os.cpu_count()} CPUs, EventsExecutor')
    for mode, composed in (('separate', False), ('composed', True)):
        ceiling = max(ping_pong(args.steps, mode) for _ in range(args.repeat))
        runs = [loop_run(composed, args.steps) for _ in range(args.repeat)]
        rate, result = max(runs, key=lambda r: r[0])
        memory = ', '.join(f'{role} {mb:.0f} MB' for role, mb in result.peak_rss_mb.items()
                           if mb)
        print(f'{mode}: full loop {rate:,.0f} steps/s (run wall {result.wall_s:.2f} s incl. '
              f'start-up; peak memory {memory})')
        print(f'{mode}: bare ping-pong ceiling {ceiling:,.0f} round trips/s')
        print(f'{mode}: ratio {rate / ceiling:.2f} (target >= 0.8)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
