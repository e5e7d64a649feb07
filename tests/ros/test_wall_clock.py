"""The loop on the wall clock over DDS: the bag is its own proof of what happened (the
direct loop fed the commands it records as applied gives the same trajectory, bit for
bit), late steps are counted the same by the plant and by the analysis, a timing study
sweeps and reports, and bad values are refused in one line."""

import csv
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from vdp_bringup.analysis.real_time import held_commands
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.analysis.show import summary_line
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.load import BUSY_LOOP
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, sweep
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid
from vdp_plant.timing import timing_line

SUMMARY_KEYS = ('timed_steps', 'late_steps', 'late_share', 'longest_late_run', 'unanswered',
                'latency_p50_s', 'latency_p99_s', 'latency_max_s', 'tick_lag_p99_s', 'pace')


@pytest.mark.parametrize('controller, composed, delay', [('c', False, 1), ('ff', True, 0)])
def test_a_wall_clock_run_is_the_direct_loop_fed_its_recorded_commands(bag_path, controller,
                                                                       composed, delay):
    # A controller slower than the loop's step, so that steps hold older commands.
    config = RunConfig(bag=bag_path(), controller=controller, t_end=2.0, clock='wall',
                       composed=composed, delay_steps=delay, force_limit=30.0,
                       params={'controller': {'step_delay': 0.013}})
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    held = held_commands(record)
    assert not np.isnan(held).any()  # every command a step held is in the bag
    assert (record.timing['age_steps'][1:] > 0).any()  # and some were old
    commands = iter(held)
    want = simulate(lambda t, x, v: next(commands, 0.0), time_grid(0.01, 2.0), 1.0,
                    actuator=Actuator(delay, 30.0))
    for name in ('x', 'v'):
        assert_array_equal(getattr(record, name), getattr(want, name), err_msg=name)
    assert_array_equal(record.applied[:-1], want.applied)  # the plant's recorded effort


def test_late_steps_are_counted_the_same_by_the_plant_and_the_analysis(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', t_end=2.0, clock='wall',
                       params={'controller': {'step_delay': 0.02}})
    result = run(config)
    assert result.ok, result.summary()
    plant = result.timing
    analysed = analyze_bag(config.bag)
    assert {key: analysed.wall_clock[key] for key in SUMMARY_KEYS} == \
        {key: plant[key] for key in SUMMARY_KEYS}
    # twice as slow as the loop: about half the steps hold an older command
    assert plant['timed_steps'] == 200 and plant['late_steps'] >= 50
    assert plant['longest_late_run'] >= 2
    record = read_run(config.bag)
    assert int(record.timing['late'][1:].sum()) == plant['late_steps']
    assert f"late {plant['late_share']:.2%} of steps" in result.summary()
    assert timing_line(plant) in summary_line(config.bag, record)  # vdp show, from the bag
    assert analysed.variant == {'clock': 'wall', 'step_delay': 0.02}


def test_an_idle_fast_controller_at_100_hz_has_no_late_step(bag_path):
    result = run(RunConfig(bag=bag_path(), controller='ff', t_end=3.0, clock='wall'))
    assert result.ok, result.summary()
    # A bound that only a broken loop misses: an idle machine gives no late step at all.
    assert result.timing['late_share'] < 0.02 and result.timing['unanswered'] == 0
    assert result.timing['timed_steps'] == 300


def test_real_time_priority_runs_the_plant_under_sched_fifo(bag_path):
    probe = subprocess.run(['chrt', '-f', '10', 'true'], capture_output=True, check=False)
    if probe.returncode:
        pytest.skip('SCHED_FIFO is not permitted on this machine')
    result = run(RunConfig(bag=bag_path(), controller='ff', t_end=1.0, clock='wall',
                           rt_priority=10))
    assert result.ok, result.summary()
    assert result.timing['rt_priority'] == 10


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


def test_a_timing_study_sweeps_clock_and_load_and_reports_wall_beside_lockstep(tmp_path):
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'], t_end=2.0,
                     vary={'clock': ['lockstep', 'wall']}, variants=[{'cpu_load': 1}])
    rows = sweep(spec, tmp_path / 'runs', progress=False)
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


@pytest.mark.parametrize('args, message', [
    (['--clock', 'walls'], "argument --clock: invalid choice: 'walls' (choose from "
                           "'lockstep', 'wall')"),
    (['--real-time-factor', '0'], "argument --real-time-factor: must be > 0, got '0'"),
    (['--real-time-factor', '-1'], "argument --real-time-factor: must be > 0, got '-1'"),
    (['--rt-priority', '100'], 'error: rt_priority: must be 1..99 (SCHED_FIFO), got 100')])
def test_bad_clock_values_get_one_line_and_exit_2(tmp_path, args, message):
    result = subprocess.run(['vdp', 'run', '--bag', str(tmp_path / 'b'), *args],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith(message), result.stderr
    assert not (tmp_path / 'b').exists()


@pytest.mark.skipif(shutil.which('setpriv') is None, reason='no setpriv (util-linux)')
def test_a_real_time_priority_the_machine_does_not_grant_is_refused_in_one_line(tmp_path):
    # Without CAP_SYS_NICE (and no rtprio limit) SCHED_FIFO is not permitted.
    result = subprocess.run(['setpriv', '--bounding-set=-sys_nice', 'vdp', 'run', '--clock',
                             'wall', '--rt-priority', '10', '--bag', str(tmp_path / 'b')],
                            capture_output=True, text=True, timeout=60)
    if result.returncode and 'setpriv' in result.stderr:
        pytest.skip(f'setpriv cannot drop CAP_SYS_NICE here: {result.stderr.strip()}')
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
