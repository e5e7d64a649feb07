"""Faults over DDS: a node killed mid-run, divergence, a slow controller, Ctrl-C on a sweep,
determinism under load.  The loop must end promptly, say why, and keep what it recorded."""

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import interrupt_when, step_payloads
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, sweep
from vdp_plant.bag import custom_data, salvageable_messages

ROOT = Path(__file__).resolve().parents[2]


def run_and_kill(config, role, after_states=300):
    """Run `config`, SIGKILL the `role` process once the bag holds `after_states` states;
    returns (result, seconds from the kill to the end of the run)."""
    pids, killed = {}, {}

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if pids and Path(config.bag).exists():
                try:
                    if os.path.getsize(next(Path(config.bag).glob('*.mcap'))) > 0:
                        break
                except StopIteration:
                    pass
            time.sleep(0.05)
        time.sleep(after_states / 2000.0 + 0.3)
        os.kill(pids[role], signal.SIGKILL)
        killed['at'] = time.monotonic()
    thread = threading.Thread(target=killer)
    thread.start()
    result = run(config, on_start=pids.update)
    thread.join()
    return result, time.monotonic() - killed['at'], pids


def assert_gone(pids):
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def assert_no_gap(record):
    n = len(record.t)
    assert np.allclose(record.t, np.arange(n) * 0.01, rtol=0, atol=1e-9)
    assert np.isfinite(record.force[:n - 2]).all()


def test_controller_killed_mid_run(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=200.0,
                       params={'plant': {'step_timeout': 1.0}})
    result, after_kill, pids = run_and_kill(config, 'controller')
    assert result.status == 'failed'
    assert 'no command from the controller for step' in result.reason
    assert 'last step done' in result.reason and 'controller exited with code -9' in result.reason
    assert after_kill < 15
    record = read_run(config.bag)
    assert 0 < len(record.t) < 20001
    # Every step up to the kill: the states have no gap and each has its command, except
    # the last: the controller's final command may reach the plant and never the recorder.
    assert len(record.t) - 2 <= record.counts['/vdp/command'] <= len(record.t) - 1
    assert_no_gap(record)
    assert record.status['state'] == 'failed'
    assert result.returncodes['plant'] == 1
    assert_gone(pids)


def test_recorder_killed_mid_run(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=200.0)
    # Long enough for the MCAP writer to have completed chunks (about 2,400 steps each).
    result, after_kill, pids = run_and_kill(config, 'recorder', after_states=6000)
    assert after_kill < 10
    assert result.status == 'failed'
    assert result.reason.startswith('recorder exited with code -9')
    assert 'the bag was not finalized' in result.reason
    salvaged = int(result.reason.split('not finalized: ')[1].split()[0])
    assert salvaged > 0
    assert salvaged == salvageable_messages(config.bag)  # what a stream read still yields
    assert_gone(pids)


def test_plant_killed_the_others_exit_by_themselves(bag_path):
    config = RunConfig(bag=bag_path(), controller='c', t_end=200.0)
    result, after_kill, pids = run_and_kill(config, 'plant')
    assert result.status == 'failed'
    assert result.returncodes['controller'] == 1 and result.returncodes['recorder'] == 1
    assert 'plant fell silent' in result.logs['controller']
    assert after_kill < 12  # plant_timeout 6 s, then exit
    record = read_run(config.bag)  # the recorder closed its bag itself
    assert len(record.t) > 0 and custom_data(config.bag)['vdp.recorder']['complete'] is False
    assert_gone(pids)


def test_divergence_ends_the_run_and_is_reported(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=20.0,
                       params={'plant': {'state_bound': 3.0}})
    result = run(config)
    assert result.status == 'diverged' and result.reason.startswith('diverged at t=')
    record = read_run(config.bag)
    assert record.status['state'] == 'diverged'
    assert np.max(np.abs(record.x)) <= 3.0 and len(record.t) < 2001
    count, problems, _ = write_report(Path(config.bag).parent, Path(config.bag).parent / 'rep')
    assert count == 0 and 'the run did not finish (diverged: diverged at t=' in problems[0]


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


def test_ctrl_c_on_a_sweep_stops_every_run_and_keeps_finished_bags(tmp_path):
    out = tmp_path / 'runs'
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'], t_end=1.0)
    sweep(spec, out, jobs=1, progress=False)  # one finished bag first
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'vdp'), 'sweep', '--controllers', 'ff,fb,c',
                             '--mu', '1', '--lam', '5,3', '--t-end', '100', '--jobs', '2',
                             '--quiet', '--out', str(out)], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out_text, err_text = interrupt_when(
        proc, lambda: any((out / name).exists() for name in ('fb_mu1_lam5', 'c_mu1_lam5')),
        settle_s=2.0)
    assert proc.returncode == 130, out_text + err_text
    assert read_run(out / 'ff_mu1_lam5').counts['/vdp/state'] == 101  # kept as it was
    interrupted = [name for name in ('fb_mu1_lam5', 'c_mu1_lam5') if (out / name).exists()]
    assert interrupted  # the runs under way left their bags: readable, marked incomplete
    for name in interrupted:
        assert custom_data(out / name)['vdp.recorder']['complete'] is False
    left = subprocess.run(['pgrep', '-f', 'vdp-run-'], capture_output=True, text=True).stdout
    assert left == ''


def test_a_run_past_its_wall_limit_is_stopped_and_says_so(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=50.0, timeout=3.0,
                       params={'controller': {'step_delay': 0.01}})
    started = time.monotonic()
    result = run(config)
    assert time.monotonic() - started < 15
    assert result.status == 'failed' and result.reason == 'the run did not end within its 3 s limit'
    assert read_run(config.bag).counts['/vdp/state'] > 0  # what was recorded is kept
