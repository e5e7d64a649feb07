"""Faults over DDS: a node killed mid-run, divergence, a slow controller, Ctrl-C on a sweep,
determinism under load.  The loop must end promptly, say why, and keep what it recorded."""

import csv
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import (
    INTERRUPTIONS,
    TAG_VARIABLE,
    assert_gone,
    interrupt_when,
    run_and_kill,
    step_payloads,
    tagged_processes,
)
from skips import skip, skip_unless
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, sweep
from vdp_plant.bag import custom_data, salvageable_messages
from vdp_plant.teardown import NATIVE_GRACE_S, TEARDOWN_LIMIT_S

ROOT = Path(__file__).resolve().parents[2]

# docs/faults.md: who notices each fault, after how long (the defaults: the plant's
# step_timeout 5 s and recorder_timeout 1.5 s, the peers' plant_timeout 6 s; a dead
# process the launcher sees at once), and that the run then ends within that + 3 s, or
# at most one bounded teardown later where Fast DDS holds a peer up (a few runs in 100).
STEP_TIMEOUT_S, RECORDER_TIMEOUT_S, PLANT_TIMEOUT_S = 5.0, 1.5, 6.0
ENDS_WITHIN_S = 3.0 + TEARDOWN_LIMIT_S + NATIVE_GRACE_S


def assert_no_gap(record):
    n = len(record.t)
    assert np.allclose(record.t, np.arange(n) * 0.01, rtol=0, atol=1e-9)
    assert np.isfinite(record.force[:n - 2]).all()


@pytest.mark.paired  # bounds in wall seconds
def test_controller_killed_mid_run(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=200.0,
                       params={'plant': {'step_timeout': 1.0}})
    result, after_kill, pids = run_and_kill(config, 'controller')
    assert result.status == 'failed'
    assert 'no command from the controller for step' in result.reason
    assert 'last step done' in result.reason and 'controller exited with code -9' in result.reason
    assert after_kill <= 1.0 + ENDS_WITHIN_S  # its step_timeout + the bound
    assert result.returncodes['recorder'] == 0, result.logs['recorder'][-2000:]
    record = read_run(config.bag)
    assert 0 < len(record.t) < 20001
    # Every step up to the kill: the states have no gap and each has its command, except
    # at the very end.  The controller's writer delivers each command to its two readers
    # one after the other, and the kill can fall in between: its final command may reach
    # the plant and never the recorder (one command fewer than states), or the recorder
    # and never the plant (as many commands as states, the last one never applied).
    assert len(record.t) - 2 <= record.counts['/vdp/command'] <= len(record.t)
    assert_no_gap(record)
    assert record.status['state'] == 'failed'
    assert result.returncodes['plant'] == 1
    assert_gone(pids)


@pytest.mark.paired
def test_recorder_killed_mid_run(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=200.0)
    # Long enough for the MCAP writer to have completed chunks (about 2,400 steps each).
    result, after_kill, pids = run_and_kill(config, 'recorder', after_states=6000)
    assert after_kill <= ENDS_WITHIN_S  # a dead recorder is seen at once
    assert result.status == 'failed'
    # The plant's own count of the steps it did, and no INFO line quoted as a reason.
    assert result.reason.startswith(f'plant: stopped before the end of the run: {result.steps} '
                                    'steps done; recorder exited with code -9;'), result.reason
    assert result.steps > 6000 and 'configuration:' not in result.reason
    assert 'the bag was not finalized' in result.reason
    salvaged = int(result.reason.split('not finalized: ')[1].split()[0])
    assert salvaged > 0
    assert salvaged == salvageable_messages(config.bag)  # what a stream read still yields
    assert_gone(pids)


PEER_FAULTS = [
    ('controller', signal.SIGSTOP, 'no command from the controller for step', STEP_TIMEOUT_S),
    ('controller', signal.SIGKILL, 'no command from the controller for step', STEP_TIMEOUT_S),
    # The plant's heartbeat check (recorder_timeout), not the launcher, ends this run.
    ('recorder', signal.SIGSTOP, 'the recorder stopped answering: no heartbeat from it for',
     RECORDER_TIMEOUT_S),
    ('recorder', signal.SIGKILL, 'recorder exited with code -9', 0.0),
    ('plant', signal.SIGSTOP, 'the plant fell silent', PLANT_TIMEOUT_S),
    ('plant', signal.SIGKILL, 'plant exited with code -9', 0.0),
]


@pytest.mark.paired
@pytest.mark.parametrize('role, sig, says, noticed_after', PEER_FAULTS,
                         ids=[f'{role}-{sig.name}' for role, sig, *_ in PEER_FAULTS])
def test_a_hung_or_dead_peer_ends_the_run_promptly_and_says_why(bag_path, role, sig, says,
                                                                noticed_after):
    """SIGSTOP stands for a process stuck in a system call or a debugger; SIGKILL for a
    crash.  The run ends by itself within the bound docs/faults.md gives, says which peer
    stopped answering, leaves no process behind, and a live recorder's bag is closed and
    readable."""
    config = RunConfig(bag=bag_path(), controller='c', t_end=200.0)
    segments = []
    result, after_signal, pids = run_and_kill(config, role, after_states=3000, sig=sig,
                                              segments=segments)
    assert result.status == 'failed'
    assert says in result.reason, result.reason
    print(f'ended {after_signal:.2f} s after the signal')
    assert after_signal <= noticed_after + ENDS_WITHIN_S, \
        (result.reason, {role: log[-1500:] for role, log in result.logs.items()})
    assert_gone(pids)
    assert len(segments) == 1  # its participant's
    if sig == signal.SIGSTOP:  # the launcher killed it, and removed its shared memory
        assert not Path(segments[0]).exists()
    if role == 'controller':
        # It closed the bag itself, with no wait for a command the dead or stopped
        # controller gave the plant only (about 1 run in 10 stops it in between).
        assert result.returncodes['recorder'] == 0, result.logs['recorder'][-2000:]
    if role != 'recorder':
        record = read_run(config.bag)
        assert len(record.t) > 1000 and record.counts['/vdp/state'] == len(record.t)
    else:
        assert 'steps done' in result.reason and result.steps > 1000


@pytest.mark.paired  # a bound in wall seconds
def test_a_hung_recorder_is_named_when_the_history_fills_before_its_heartbeat_is_missed(
        bag_path):
    """On a fast loop a stopped recorder's unacknowledged samples fill a writer's history
    before recorder_timeout (a random failure of the test above, on a fast day): made
    certain here with a recorder_timeout of 60 s.  Whichever history fills first, the
    plant's (its publish fails) or the controller's (the controller fails, and the step's
    command never comes, or its resend fails: both seen on clean clones), the run ends long
    before the 60 s, and its reason names the recorder by its missed heartbeat all the same."""
    config = RunConfig(bag=bag_path(), controller='c', t_end=200.0,
                       params={'plant': {'recorder_timeout': 60.0}})
    result, after_signal, pids = run_and_kill(config, 'recorder', after_states=3000,
                                              sig=signal.SIGSTOP)
    assert result.status == 'failed'
    assert 'plant: failed with' in result.reason and \
        ': the recorder stopped answering: no heartbeat from it for' in result.reason, \
        result.reason
    assert re.search(r'and (publishing step \d+ failed|no command from the controller for '
                     r'step \d+ t=[\d.]+ within 5 s)', result.reason), result.reason
    print(f'ended {after_signal:.2f} s after the signal: {result.reason[:160]}')
    assert after_signal <= 30.0, after_signal  # the history, not the 60 s watchdog
    assert_gone(pids)


def test_divergence_ends_the_run_and_is_reported(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=20.0,
                       params={'plant': {'state_bound': 3.0}})
    result = run(config)
    assert result.status == 'diverged' and result.reason.startswith('diverged at t='), \
        result.summary()
    record = read_run(config.bag)
    assert record.status['state'] == 'diverged'
    assert np.max(np.abs(record.x)) <= 3.0 and len(record.t) < 2001
    # The analysis counts it, as a run that did not converge (a study of non-ideal loops
    # has them), in the table of every run; the paper's tables keep finished runs.
    out = Path(config.bag).parent / 'rep'
    count, problems, files = write_report(Path(config.bag).parent, out)
    assert count == 1 and not problems and 'table4_relative_error.csv' in files
    with open(out / 'robustness.csv', newline='') as stream:
        (row,) = csv.DictReader(stream)
    assert (row['controller'], row['variant'], row['converged']) == ('FF', 'nominal', 'diverged')


def test_slow_controller_changes_nothing_in_the_bag(bag_path):
    fast = RunConfig(bag=bag_path('fast'), controller='c', t_end=1.0)
    slow = RunConfig(bag=bag_path('slow'), controller='c', t_end=1.0,
                     params={'controller': {'step_delay': 0.01}})
    assert run(fast).ok
    result = run(slow)
    assert result.ok and result.wall_s > 1.0
    assert step_payloads(fast.bag) == step_payloads(slow.bag)


def test_same_parameters_give_identical_payloads_under_cpu_load(bag_path):
    burner = subprocess.Popen(['python3', '-c', 'while True: pass'])
    try:
        first = RunConfig(bag=bag_path('a'), controller='fb', t_end=5.0)
        second = RunConfig(bag=bag_path('b'), controller='fb', t_end=5.0)
        assert run(first).ok and run(second).ok
    finally:
        burner.kill()
    assert step_payloads(first.bag) == step_payloads(second.bag)


@pytest.mark.parametrize('how', sorted(INTERRUPTIONS))
def test_ctrl_c_or_sigterm_on_a_sweep_stops_every_run_and_keeps_finished_bags(tmp_path, how):
    out = tmp_path / 'runs'
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'], t_end=1.0)
    sweep(spec, out, jobs=1, progress=False)  # one finished bag first
    tag = f'ctrl-c-{os.getpid()}-{time.monotonic_ns()}'  # marks this sweep's processes
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'vdp'), 'sweep', '--controllers', 'ff,fb,c',
                             '--mu', '1', '--lam', '5,3', '--t-end', '1000', '--jobs', '2',
                             '--quiet', '--out', str(out)], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, **{TAG_VARIABLE: tag}))
    out_text, err_text = interrupt_when(
        proc, lambda: any((out / name).exists() for name in ('fb_mu1_lam5', 'c_mu1_lam5')),
        settle_s=2.0, how=how)
    assert proc.returncode == 130, out_text + err_text
    assert read_run(out / 'ff_mu1_lam5').counts['/vdp/state'] == 101  # kept as it was
    interrupted = [name for name in ('fb_mu1_lam5', 'c_mu1_lam5') if (out / name).exists()]
    assert interrupted  # the runs under way left their bags: readable, marked incomplete
    for name in interrupted:
        assert custom_data(out / name)['vdp.recorder']['complete'] is False
    # No process of this sweep is left (graph workers, their episodes' processes): found by
    # the tag they inherit, not by name, since other runs may share the host.
    assert tagged_processes(tag) == []
    # The next sweep of the grid (shorter, to be quick) keeps the finished bag and runs the
    # interrupted and the never started again.
    kept = step_payloads(out / 'ff_mu1_lam5')
    again = SweepSpec(cases=[Case(1.0, 5.0), Case(1.0, 3.0)], controllers=['ff', 'fb', 'c'],
                      t_end=1.0)
    rows = {row['name']: row for row in sweep(again, out, jobs=2, progress=False)}
    assert rows['ff_mu1_lam5']['reason'] == 'kept from an earlier sweep'
    assert step_payloads(out / 'ff_mu1_lam5') == kept
    for name, row in rows.items():
        assert row['status'] == 'finished', row
        assert custom_data(out / name)['vdp.recorder']['complete'] is True
    assert sorted(rows) == sorted(f'{c}_mu1_lam{lam}' for c in ('ff', 'fb', 'c') for lam in (5, 3))


@pytest.mark.alone
def test_a_run_past_its_wall_limit_is_stopped_and_says_so(bag_path):
    # The limit is the whole run's, start-up included: one shorter than this machine's
    # start-up would rightly leave no bag (the run never started).  So it is sized from a
    # start-up measured here: a run of one step, then 3 s of loop beyond it.
    short = run(RunConfig(bag=bag_path('start-up'), controller='ff', t_end=0.01))
    assert short.status == 'finished', short.reason
    limit = round(short.wall_s + 3.0)
    config = RunConfig(bag=bag_path(), controller='ff', t_end=50.0, timeout=limit,
                       params={'controller': {'step_delay': 0.01}})  # 50 s of wall at least
    started = time.monotonic()
    result = run(config)
    assert time.monotonic() - started < limit + 12
    assert result.status == 'failed' and \
        result.reason == f'the run did not end within its {limit:g} s limit'
    recorded = read_run(config.bag).counts['/vdp/state']
    assert 0 < recorded < 5001  # what was recorded is kept; the run was cut short


@skip_unless(os.geteuid() == 0, 'tmpfs')
def test_a_full_disk_ends_the_run_with_the_bag_readable_to_its_last_chunk(tmp_path):
    disk = tmp_path / 'tiny'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=4m', 'tmpfs', str(disk)],
                             capture_output=True, text=True)
    if mounted.returncode:
        skip('tmpfs', mounted.stderr.strip())
    try:
        # Uncompressed, so that 200 s of steps are more than the disk holds.
        config = RunConfig(bag=str(disk / 'bag'), controller='ff', t_end=200.0,
                           compression='none')
        result = run(config)
        assert result.status == 'failed'
        assert 'recorder exited with code 1: disk full: [Errno 28]' in result.reason
        assert result.steps > 5000  # the plant's count: about 4 MB of bag at 470 bytes a step
        salvaged = salvageable_messages(config.bag)
        assert salvaged > 4 * 5000 and f'{salvaged} messages are readable' in result.reason
    finally:
        subprocess.run(['umount', str(disk)], check=True)
