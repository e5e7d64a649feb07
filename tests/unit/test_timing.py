"""The wall clock's bookkeeping (vdp_plant.timing) and the timing axes of a study, without
ROS: which command each step held, its latency, the late steps and their summary."""

import json
import math
import os

import numpy as np
import pytest
from numpy.testing import assert_allclose

from helpers import taskset_ranges
from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.executables import role_prefix
from vdp_bringup.study import apply_variant, recorded_variant
from vdp_plant.errors import ParameterError
from vdp_plant.timing import WallClockTiming, longest_run, timing_line, timing_summary


def test_each_step_holds_the_newest_command_and_reports_it_in_step_order():
    timing = WallClockTiming()
    timing.published(0, 0.0)
    timing.published(0, 1.0)  # the handshake sends state 0 again: the last copy counts
    assert timing.arrived(0, 1.5) and not timing.arrived(0, 1.6)  # a second copy is not news
    timing.tick(0, 0.0)  # step 0 at tick 1 with command 0
    timing.published(1, 2.0)
    assert timing.settled() == [(1, (0.0, 0.5, 0.0, 0.0))]
    timing.tick(1, 0.1)  # command 1 has not come: step 1 holds command 0, late
    timing.published(2, 3.0)
    assert timing.settled() == []  # its latency is not known yet
    assert timing.arrived(1, 3.25)  # late, but the newest: held from now on
    assert timing.settled() == [(2, (1.0, 1.25, 1.0, 0.1))]
    timing.tick(2, 0.0)
    timing.published(3, 4.0)
    timing.tick(3, 0.0)  # commands 2 and 3 never come before the end
    assert timing.settled(final=True) == [(3, (1.0, math.nan, 1.0, 0.0)),
                                          (4, (2.0, math.nan, 1.0, 0.0))]
    assert list(timing.age) == [0, 1, 1, 2] and list(timing.late) == [0, 1, 1, 1]
    assert timing.held == 1


def test_a_command_overtaken_by_a_newer_one_counts_as_never_arrived():
    timing = WallClockTiming()
    for k in range(3):
        timing.published(k, float(k))
    timing.arrived(0, 0.2)
    timing.tick(0, 0.0)
    timing.tick(1, 0.0)
    assert timing.arrived(2, 2.4)  # command 1 was lost, say: step 1 is settled without it
    reported = timing.settled()
    assert [k for k, _ in reported] == [1, 2]
    assert math.isnan(reported[1][1][1]) and reported[1][1][2] == 1.0


def test_the_summary_counts_as_numpy_does():
    rng = np.random.default_rng(3)
    latency = rng.exponential(1e-3, 500)
    latency[[10, 11]] = np.nan  # two commands that never came
    late = latency > 2e-3
    late[[10, 11]] = True
    lag = rng.uniform(0, 1e-4, 500)
    summary = timing_summary(latency, late, lag, 1e-3)
    arrived = latency[~np.isnan(latency)]
    assert_allclose([summary['latency_p50_s'], summary['latency_p99_s'],
                     summary['latency_max_s'], summary['tick_lag_p99_s']],
                    [np.median(arrived), np.quantile(arrived, 0.99), arrived.max(),
                     np.quantile(lag, 0.99)])
    assert summary['late_steps'] == late.sum() and summary['unanswered'] == 2
    assert summary['late_share'] == pytest.approx(late.mean())
    assert summary['pace'] == pytest.approx(0.5 / (0.5 + lag[-1]))  # 500 ticks of 1 ms


def test_the_timing_line_says_each_figure():
    summary = {'latency_p50_s': 0.00123, 'latency_p99_s': 0.0345, 'latency_max_s': 0.1,
               'late_share': 0.125, 'late_steps': 25, 'longest_late_run': 3, 'pace': 0.987}
    assert timing_line(summary) == ('latency p50 1.23 ms, p99 34.5 ms, max 100 ms; late 12.50% '
                                    'of steps (25, longest run 3); the plant kept 99% of its '
                                    'rate')


@pytest.mark.parametrize('flags, longest', [([], 0), ([0, 0], 0), ([1, 0, 1, 1, 0], 2),
                                             ([1, 1, 1], 3)])
def test_longest_run_of_late_steps(flags, longest):
    assert longest_run(flags) == longest


def test_the_timing_axes_set_the_run_and_are_read_back_from_the_bag():
    config = apply_variant(RunConfig(bag='b', controller='c'), (
        ('clock', 'wall'), ('dt', '0.002'), ('real_time_factor', '2'), ('composed', 'true'),
        ('step_delay', '0.004'), ('cpu_load', '2'), ('rt_priority', '10'),
        ('loop_cpus', '3,0-1')))
    assert (config.clock, config.dt, config.real_time_factor, config.composed,
            config.cpu_load, config.rt_priority, config.loop_cpus) == \
        ('wall', 0.002, 2.0, True, 2, 10, '0-1,3')
    assert config.params['controller']['step_delay'] == 0.004
    params = config.node_parameters()
    # The recorder is not told of /vdp/timing: the plant announces it (tests/ros/test_wall_clock)
    assert params['plant']['clock'] == 'wall' and 'topics' not in params['recorder']
    plant = {**params['plant'], 'mu': 1.0}
    controller = {'mu': 1.0, 'lam': 5.0, 'step_delay': 0.004}
    launch = json.loads(params['recorder']['launch'])
    assert launch == {'composed': True, 'cpu_load': 2, 'rt_priority': 10, 'plant': 'python',
                      'loop_cpus': '0-1,3'}
    assert recorded_variant(plant, controller, launch) == {
        'dt': 0.002, 'clock': 'wall', 'real_time_factor': 2.0, 'step_delay': 0.004,
        'composed': True, 'cpu_load': 2, 'rt_priority': 10, 'loop_cpus': '0-1,3'}
    # in lockstep, composed or not gives the same bag: it is no variant there
    lockstep = {**plant, 'clock': 'lockstep', 'dt': 0.01, 'real_time_factor': 1.0}
    assert recorded_variant(lockstep, {'mu': 1.0}, {'composed': True}) == {}


@pytest.mark.parametrize('field, value, message', [
    ('clock', 'walls', "clock: must be one of lockstep, wall, got 'walls'"),
    ('real_time_factor', 0.0, 'real_time_factor: must be > 0, got 0.0'),
    ('real_time_factor', -2.0, 'real_time_factor: must be > 0, got -2.0'),
    ('cpu_load', 1.5, 'cpu_load: must be a whole number >= 0, got 1.5'),
    ('rt_priority', 100, r'rt_priority: must be 1\.\.99 \(SCHED_FIFO\), got 100'),
    ('loop_cpus', '1-', r"loop_cpus: must be CPUs as taskset takes them \('1', '0,2', "
                        r"'2-3'\), got '1-'"),
    ('loop_cpus', '2-1', r"loop_cpus: must be CPUs as taskset takes them .*, got '2-1'")])
def test_bad_timing_values_are_refused_in_one_line(field, value, message):
    with pytest.raises(ParameterError, match=f'^{message}$'):
        RunConfig(bag='b', **{field: value}).validated()


def test_loop_cpus_are_refused_where_the_machine_has_not_got_them_or_no_cpu_is_left():
    allowed = sorted(os.sched_getaffinity(0))
    every = taskset_ranges(allowed)
    beyond = allowed[-1] + 1
    with pytest.raises(ParameterError, match=f'^loop_cpus: CPU {beyond} is not one this '
                       f'machine lets the run use \\(it may use {every}\\)$'):
        RunConfig(bag='b', clock='wall', loop_cpus=f'{allowed[0]},{beyond}').validated()
    with pytest.raises(ParameterError, match=f'^loop_cpus: {every} leaves no CPU for the '
                       f'recorder \\(the run may use {every}\\); leave it one, or give '
                       '--composed$'):
        RunConfig(bag='b', clock='wall', loop_cpus=every).validated()
    RunConfig(bag='b', clock='wall', loop_cpus=every, composed=True).validated()  # one process


def test_each_process_is_pinned_and_prioritised_as_its_role_says():
    allowed = sorted(os.sched_getaffinity(0))
    loop, rest = str(allowed[-1]), ','.join(map(str, allowed[:-1]))
    config = RunConfig(bag='b', clock='wall', loop_cpus=loop, rt_priority=10)
    assert role_prefix(config, 'plant') == ['taskset', '-c', loop, 'chrt', '-f', '10']
    assert role_prefix(config, 'controller') == role_prefix(config, 'plant')
    assert role_prefix(config, 'recorder') == ['taskset', '-c', rest, 'chrt', '-f', '10']
    assert role_prefix(RunConfig(bag='b', clock='wall'), 'recorder') == []
    # CPU 0 given as a number is CPU 0, not "none"
    assert role_prefix(RunConfig(bag='b', clock='wall', loop_cpus=0), 'plant') == \
        ['taskset', '-c', '0']


def test_a_composed_value_that_is_no_yes_or_no_is_refused():
    with pytest.raises(ParameterError, match="^composed: must be true or false, got 'maybe'$"):
        apply_variant(RunConfig(bag='b'), (('composed', 'maybe'),))


def test_the_clock_names_are_the_plants_strategies():
    from vdp_plant.plant_clocks import STRATEGIES
    from vdp_plant.timing import CLOCKS
    assert tuple(STRATEGIES) == CLOCKS
