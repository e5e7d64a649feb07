"""The loop on the wall clock over DDS: the bag is its own proof of what happened (the
direct loop fed the commands it records as applied gives the same trajectory, bit for
bit), late steps are counted the same by the plant and by the analysis, a timing study
sweeps and reports, and bad values are refused in one line."""

import contextlib
import csv
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from numpy.testing import assert_array_equal

from helpers import (
    SUMMARY_KEYS,
    TAG_VARIABLE,
    native_executable,
    state_arrivals,
    summary_from_the_recorded_steps,
    tagged,
    taskset_ranges,
    wait_for,
)
from skips import skip, skip_unless
from vdp_bringup.analysis.real_time import held_commands
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.analysis.show import summary_line
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.domains import domain_lease
from vdp_bringup.launcher.executables import BLAS_THREADS_VARIABLE
from vdp_bringup.launcher.load import BUSY_LOOP
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, sweep
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

# Each test of a wall-clock run is `alone`: the machine must be its own.  The refusals
# start no run, and run beside the rest.
WALL_CLOCK = pytest.mark.alone



# Composed, the plant and the controller share one executor, so a step holds an older
# command only now and then (1-5 steps of 200 in 2 s, and once none of 200, which failed
# the check below): that run is 8 s, about a dozen old steps.
@WALL_CLOCK
@pytest.mark.parametrize('controller, composed, delay, t_end',
                         [('c', False, 1, 2.0), ('ff', True, 0, 8.0)])
def test_a_wall_clock_run_is_the_direct_loop_fed_its_recorded_commands(bag_path, controller,
                                                                       composed, delay, t_end):
    # A controller slower than the loop's step, so that steps hold older commands.
    config = RunConfig(bag=bag_path(), controller=controller, t_end=t_end, clock='wall',
                       composed=composed, delay_steps=delay, force_limit=30.0,
                       params={'controller': {'step_delay': 0.013}})
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    held = held_commands(record)
    assert not np.isnan(held).any()  # every command a step held is in the bag
    assert (record.timing['age_steps'][1:] > 0).any()  # and some were old
    commands = iter(held)
    want = simulate(lambda t, x, v: next(commands, 0.0), time_grid(0.01, t_end), 1.0,
                    actuator=Actuator(delay, 30.0))
    for name in ('x', 'v'):
        assert_array_equal(getattr(record, name), getattr(want, name), err_msg=name)
    assert_array_equal(record.applied[:-1], want.applied)  # the plant's recorded effort


@WALL_CLOCK
def test_the_c_controller_on_rcl_holds_the_wall_clocks_proof(tmp_path):
    """The native controller (docs/protocol.md's C example), as `scripts/bench --only
    realtime` runs it at 1 kHz: its bag is its own proof, as a Python controller's is."""
    config = RunConfig(bag=str(tmp_path / 'native'), controller='external',
                       controller_cmd=native_executable('native_controller'), clock='wall',
                       dt=0.001, t_end=1.0)
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    assert record.run_info['controller']['controller'] == 'native_c'
    assert result.timing['timed_steps'] == 1000
    commands = iter(held_commands(record))
    want = simulate(lambda t, x, v: next(commands, 0.0), time_grid(0.001, 1.0), 1.0)
    for name in ('x', 'v'):
        assert_array_equal(getattr(record, name), getattr(want, name), err_msg=name)


@WALL_CLOCK
def test_late_steps_are_counted_the_same_by_the_plant_and_the_analysis(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=2.0, clock='wall',
                       params={'controller': {'step_delay': 0.02}})
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    counted = summary_from_the_recorded_steps(record.timing, 0.01)
    plant, analysed = result.timing, analyze_bag(config.bag)
    for summary in (plant, analysed.wall_clock):
        assert {key: summary[key] for key in SUMMARY_KEYS} == pytest.approx(counted, rel=1e-12)
    # twice as slow as the loop: about half the steps hold an older command
    assert plant['timed_steps'] == 200 and plant['late_steps'] >= 50
    assert plant['longest_late_run'] >= 2
    said = (f"late {counted['late_share']:.2%} of steps ({counted['late_steps']}, longest run "
            f"{counted['longest_late_run']})")
    assert said in result.summary()
    assert said in summary_line(config.bag, record)  # vdp show, from the bag
    assert analysed.variant == {'clock': 'wall', 'step_delay': 0.02}


@WALL_CLOCK
def test_an_idle_fast_controller_at_100_hz_answers_every_step(bag_path):
    result = run(RunConfig(bag=bag_path(), controller='ff', t_end=3.0, clock='wall'))
    assert result.ok, result.summary()
    # How many are late is a measurement (scripts/bench --only realtime), not a test's.
    assert result.timing['timed_steps'] == 300
    assert result.timing['unanswered'] == 0  # a fast law: no command is ever overtaken


@WALL_CLOCK
@pytest.mark.parametrize('t_end, factor', [(5.0, 1.0), (20.0, 4.0)])
def test_the_plant_steps_every_dt_over_the_real_time_factor(bag_path, t_end, factor):
    """Seen from outside: the plant writes the states one tick of dt / real_time_factor
    apart, behind that schedule by just what it recorded as its ticks' lag.  The writes'
    times are those its DDS layer stamps each sample with, read by a listener of this
    process (5 s of wall time each: a listener may take up to Fast DDS's 3 s announcement
    period to be discovered, and measures from the first state it gets).  Every write is
    held to the schedule, not only the first and the last, and the pace is fitted through
    those on time.  Not the arrivals: on a clean clone only 6% of a run's arrivals were
    within 50 ms of their median, its first and last ones 0.17-0.18 s before it (where
    and whose the hold-up is, is printed should it come again), and a delivery held up in
    transport or in the listener is not the plant's pace."""
    with domain_lease() as domain, state_arrivals(domain) as arrivals:
        config = RunConfig(bag=bag_path(), controller='ff', t_end=t_end, clock='wall',
                           real_time_factor=factor, domain_id=domain)
        result = run(config)
    assert result.ok, result.summary()
    lag = read_run(config.bag).timing['tick_lag_s']
    stamps = sorted(ns for ns in arrivals if ns > 0)
    steps = np.array([round(ns / 1e7) for ns in stamps])
    assert steps[-1] - steps[0] >= 0.3 * t_end / 0.01, steps  # over 1.5 s of wall time
    times = {how: np.array([getattr(arrivals[ns], how) for ns in stamps])
             for how in ('sent', 'received', 'at')}  # each on its own clock
    schedule = lag[steps] + steps * 0.01 / factor
    behind = times['sent'] - schedule  # a constant offset, but for hold-ups
    on_time = np.abs(behind - np.median(behind)) < 0.05
    assert on_time.mean() >= 0.8, spread_in_time(
        steps, {how: at - schedule for how, at in times.items()})
    pace = np.polyfit(steps[on_time], (times['sent'] - lag[steps])[on_time], 1)[0]
    assert pace == pytest.approx(0.01 / factor, rel=0.01)


def spread_in_time(steps, seen):
    """Over ten stretches of the run, the median of each of `seen`'s offsets from the
    schedule less its own median (ms): where a hold-up was, and whose."""
    lines = []
    for how, behind in seen.items():
        parts = np.array_split(behind - np.median(behind), 10)
        lines.append(f"{how}: {' '.join(f'{np.median(part) * 1e3:.0f}' for part in parts)}")
    return f'steps {steps[0]}..{steps[-1]}; ' + '; '.join(lines)


class SeenSettings:
    """What `read(pid)` says of each process of a run, read on a thread of its own once the
    run has started them (give `started` as run's on_start): the settings that chrt and
    taskset give a node just before they run it, so each is read until it is `wanted(role)`
    or 3 s have passed.  {role: what was read last} once the block ends."""

    def __init__(self, read, wanted):
        self.read, self.wanted, self.pids, self.seen = read, wanted, {}, {}
        self.thread = threading.Thread(target=self.look)

    def started(self, pids):
        self.pids.update(pids)

    def look(self):
        wait_for(lambda: self.pids, 60)
        for role, pid in self.pids.items():
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline and self.seen.get(role) != self.wanted(role):
                with contextlib.suppress(ProcessLookupError):
                    self.seen[role] = self.read(pid)
                time.sleep(0.01)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.thread.join()


@WALL_CLOCK
def test_real_time_priority_runs_every_node_of_the_run_under_sched_fifo(bag_path):
    probe = subprocess.run(['chrt', '-f', '10', 'true'], capture_output=True, text=True,
                           check=False)
    if probe.returncode:
        skip('sched-fifo', probe.stderr.strip())
    fifo_10 = (os.SCHED_FIFO, 10)
    with SeenSettings(lambda pid: (os.sched_getscheduler(pid),
                                   os.sched_getparam(pid).sched_priority),
                      lambda role: fifo_10) as policies:
        result = run(RunConfig(bag=bag_path(), controller='ff', t_end=3.0, clock='wall',
                               rt_priority=10), on_start=policies.started)
    assert result.ok, result.summary()
    assert result.timing['rt_priority'] == 10
    assert policies.seen == dict.fromkeys(('plant', 'controller', 'recorder'), fifo_10)


@WALL_CLOCK
def test_loop_cpus_pin_the_plant_and_controller_there_and_the_recorder_to_the_rest(bag_path):
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        skip('one-cpu', f'this process may run on CPU {cpus[0]} only')
    loop, rest = {cpus[-1]}, set(cpus[:-1])
    want = {'plant': loop, 'controller': loop, 'recorder': rest}
    with SeenSettings(os.sched_getaffinity, want.get) as affinities:
        result = run(RunConfig(bag=bag_path(), controller='ff', t_end=3.0, clock='wall',
                               loop_cpus=str(cpus[-1])), on_start=affinities.started)
    assert result.ok, result.summary()
    assert affinities.seen == want
    assert analyze_bag(result.bag).variant == {'clock': 'wall', 'loop_cpus': str(cpus[-1])}


class ProcessWatch:
    """Samples, on a thread of its own, this test's processes (TAG_VARIABLE) while a sweep
    runs: the most runs alive at once (one ROS domain each), the (discovery range, BLAS
    threads) the runs' processes had, and, for each busy process of a CPU load, the share
    of a core it had used by its last sample."""

    def __init__(self, tag):
        self.tag, self.most_runs, self.busy_share, self.environments = tag, 0, {}, set()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.watch)

    def watch(self):
        while not self.stop.wait(0.02):
            domains = set()
            for proc, environment in tagged(self.tag):
                if BUSY_LOOP in ' '.join(proc.info['cmdline'] or []):
                    with contextlib.suppress(psutil.Error):
                        used, alive = sum(proc.cpu_times()[:2]), time.time() - proc.info[
                            'create_time']
                        if alive > 0.2:
                            self.busy_share[proc.pid] = used / alive
                elif 'ROS_DOMAIN_ID' in environment:
                    domains.add(environment['ROS_DOMAIN_ID'])
                    self.environments.add((environment.get('ROS_AUTOMATIC_DISCOVERY_RANGE'),
                                           environment.get(BLAS_THREADS_VARIABLE)))
            self.most_runs = max(self.most_runs, len(domains))

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *_):
        self.stop.set()
        self.thread.join()


def busy_loops():
    """The busy processes of a CPU load still alive."""
    found = []
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            if BUSY_LOOP in cmdline.read_bytes().decode(errors='replace'):
                found.append(cmdline.parent.name)
        except OSError:
            pass
    return found


@WALL_CLOCK
def test_a_timing_study_sweeps_clock_and_load_and_reports_wall_beside_lockstep(tmp_path,
                                                                              monkeypatch):
    """Two jobs, yet one run at a time (docs/real-time.md: a timing run's figures are its
    own); the load of a cpu_load run is a process that keeps a core busy, and ends with it."""
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'], t_end=2.0,
                     vary={'clock': ['lockstep', 'wall']}, variants=[{'cpu_load': 1}])
    tag = f'timing-study-{os.getpid()}-{time.monotonic_ns()}'
    monkeypatch.setenv(TAG_VARIABLE, tag)
    monkeypatch.delenv(BLAS_THREADS_VARIABLE, raising=False)  # the launcher's, not a user's
    with ProcessWatch(tag) as watched:
        rows = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    assert watched.most_runs == 1
    # docs/faults.md: every launched run discovers its peers on this host only (no listener
    # of this test's is in its domain, so the setting is the launcher's own); and runs
    # numpy's BLAS on one thread (docs/benchmark.md).
    assert watched.environments == {('LOCALHOST', '1')}
    assert len(watched.busy_share) == 2, watched.busy_share  # one per cpu_load run
    assert min(watched.busy_share.values()) > 0.2, watched.busy_share  # a sleeper: ~0
    assert [r['name'] for r in rows] == ['ff_mu1_lam5_clocklockstep', 'ff_mu1_lam5_clockwall',
                                         'ff_mu1_lam5_clocklockstep_cpu_load1',
                                         'ff_mu1_lam5_clockwall_cpu_load1']
    assert all(r['status'] == 'finished' for r in rows), rows
    assert not busy_loops()  # the load ended with its run
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 4 and not problems
    assert {'timing.csv', 'timing_ff_mu1_lam5_clockwall.png',
            'timing_ff_mu1_lam5_clockwall_cpu_load1.png'} <= set(files)
    with open(tmp_path / 'report' / 'timing.csv', newline='') as stream:
        table = list(csv.DictReader(stream))
    assert [row['setting'] for row in table] == ['dt=0.01', 'dt=0.01 cpu_load=1']
    lockstep = analyze_bag(tmp_path / 'runs' / 'ff_mu1_lam5_clocklockstep')
    assert table[0]['RMS error / L (lockstep)'] == f"{lockstep.metrics['rms_last20']:.4g}"
    assert all(row['RMS error / L (wall)'] not in ('', '-') for row in table)


ALLOWED_CPUS = sorted(os.sched_getaffinity(0))


@pytest.mark.parametrize('args, message', [
    (['--clock', 'walls'], "argument --clock: invalid choice: 'walls' (choose from "
                           "'lockstep', 'wall')"),
    (['--real-time-factor', '0'], "argument --real-time-factor: must be > 0, got '0'"),
    (['--real-time-factor', '-1'], "argument --real-time-factor: must be > 0, got '-1'"),
    (['--rt-priority', '100'], 'error: rt_priority: must be 1..99 (SCHED_FIFO), got 100'),
    (['--clock', 'wall', '--loop-cpus', '0-'],
     "argument --loop-cpus: must be CPUs as taskset takes them ('1', '0,2', '2-3'), got '0-'"),
    (['--clock', 'wall', '--loop-cpus', f'{ALLOWED_CPUS[0]},{ALLOWED_CPUS[-1] + 1}'],
     f'error: loop_cpus: CPU {ALLOWED_CPUS[-1] + 1} is not one this machine lets the run use '
     f'(it may use {taskset_ranges(ALLOWED_CPUS)})')])
def test_bad_clock_values_get_one_line_and_exit_2(tmp_path, args, message):
    result = subprocess.run(['vdp', 'run', '--bag', str(tmp_path / 'b'), *args],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith(message), result.stderr
    assert not (tmp_path / 'b').exists()


@skip_unless(shutil.which('setpriv') is not None, 'setpriv')
def test_a_real_time_priority_the_machine_does_not_grant_is_refused_in_one_line(tmp_path):
    # Without CAP_SYS_NICE (and no rtprio limit) SCHED_FIFO is not permitted.
    result = subprocess.run(['setpriv', '--bounding-set=-sys_nice', 'vdp', 'run', '--clock',
                             'wall', '--rt-priority', '10', '--bag', str(tmp_path / 'b')],
                            capture_output=True, text=True, timeout=60)
    if result.returncode and 'setpriv' in result.stderr:
        skip('setpriv', result.stderr.strip())
    assert result.returncode == 2, result.stderr
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith('vdp run: error: rt_priority: SCHED_FIFO 10 is not permitted here'), \
        result.stderr
    assert 'CAP_SYS_NICE' in line and not (tmp_path / 'b').exists()


def test_a_sweep_refuses_a_bad_clock_axis_in_one_line(tmp_path):
    result = subprocess.run(['vdp', 'sweep', '--mu', '1', '--controllers', 'ff', '--vary',
                             'real_time_factor=1,0', '--out', str(tmp_path / 'o')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith(
        "real_time_factor: must be > 0, got '0'")
    assert not (tmp_path / 'o').exists()
