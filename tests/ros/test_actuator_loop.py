"""Loops that are not ideal over DDS: a delayed, saturated actuator and the adaptive MPC,
each bag equal to the same loop computed directly, bit for bit; the analysis counts the
force the actuator applied; bad values of the new axes are refused before anything runs."""

import re
import subprocess

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_controllers.mpc import MpcLaw
from vdp_controllers.mu_estimation import MuEstimator
from vdp_controllers.state_filter import StateFilter
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import SensorNoise
from vdp_plant.timebase import time_grid


def assert_bag_is_the_direct_loop(record, want):
    for name in ('x', 'v', 'force'):
        assert_array_equal(getattr(record, name), getattr(want, name), err_msg=name)
    assert_array_equal(record.applied[:-1], want.applied)  # the states' recorded effort


@pytest.mark.parametrize('controller, composed', [('c', False), ('ff', True)])
def test_a_delayed_saturated_loop_equals_the_direct_loop_bit_for_bit(bag_path, controller,
                                                                      composed):
    config = RunConfig(bag=bag_path(), controller=controller, t_end=3.0, delay_steps=2,
                       force_limit=20.0, composed=composed)
    assert run(config).ok
    record = read_run(config.bag)
    gains = resolve_gains('cooper2017', 1.0) if controller == 'c' else None
    want = simulate(make_control_law(controller, 5.0, 1.0, gains), time_grid(0.01, 3.0), 1.0,
                    actuator=Actuator(2, 20.0))
    assert_bag_is_the_direct_loop(record, want)
    assert record.applied[:2].tolist() == [0.0, 0.0] and np.max(np.abs(record.applied)) == 20.0
    assert np.max(np.abs(record.force)) > 20.0  # it was commanded more than it got
    # What acts over each step, the last one's included (no state records it), from the
    # commands alone: the one computed two steps before, clipped to the limit.
    assert_array_equal(record.applied[2:], np.clip(record.force[:-2], -20.0, 20.0))
    parameters = record.run_info['plant']['parameters']
    assert (parameters['delay_steps'], parameters['force_limit']) == (2, 20.0)


def test_the_analysis_counts_the_effort_the_actuator_applied(bag_path):
    config = RunConfig(bag=bag_path(), controller='c', t_end=3.0, force_limit=10.0)
    assert run(config).ok
    analyzed, record = analyze_bag(config.bag), read_run(config.bag)
    clipped = np.clip(record.force, -10.0, 10.0)  # computed here from the commands alone
    assert analyzed.metrics['effort'] == pytest.approx(np.sum(clipped[:-1] ** 2) * 0.01,
                                                       rel=1e-12)
    assert analyzed.metrics['effort'] < np.sum(record.force[:-1] ** 2) * 0.01
    assert analyzed.variant == {'force_limit': 10.0}


def test_the_adaptive_mpc_over_dds_equals_its_direct_loop_and_records_its_estimate(bag_path):
    config = RunConfig(bag=bag_path(), controller='ampc', mu=5.0, model_mu=3.5, t_end=2.0,
                       delay_steps=2, force_limit=400.0, noise_std=0.05, noise_seed=4)
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    # told the loop's delay, limit and sensor noise: its Kalman filter assumes the noise
    law = MpcLaw(5.0, 3.5, 0.01, delay_steps=2, force_limit=400.0,
                 estimator=MuEstimator(3.5, 0.01), state_filter=StateFilter(0.01, 0.05))
    estimates = []

    def force(t, x, v):
        value = law(t, x, v)
        estimates.append(law.mu_estimate)
        return value
    want = simulate(force, time_grid(0.01, 2.0), 5.0, noise=SensorNoise(0.05, 4),
                    actuator=Actuator(2, 400.0))
    assert_bag_is_the_direct_loop(record, want)
    assert_array_equal(record.mu_estimate, estimates)
    assert record.mu_estimate[0] == 3.5 and abs(record.mu_estimate[-1] - 5.0) < 0.1
    stats = record.custom['vdp.stats.controller']
    assert stats['final_mu_estimate'] == estimates[-1] and stats['fallbacks'] == 0
    told = record.run_info['controller']['parameters']
    assert (told['delay_steps'], told['force_limit'], told['measurement_noise']) == (2, 400.0, 0.05)


@pytest.mark.parametrize('vary, message', [
    ({'model_mu_ratio': [0]}, 'model_mu_ratio: must be > 0, got 0'),
    ({'force_limit_ratio': [-1.5]}, 'force_limit_ratio: must be > 0, got -1.5'),
    ({'delay_steps': [0.5]}, 'delay_steps: must be a whole number >= 0, got 0.5'),
    ({'force_limit': [-1]}, 'force_limit: must be >= 0, got -1')])
def test_bad_values_of_the_new_axes_are_refused_before_any_run(vary, message):
    with pytest.raises(ParameterError, match=f'^{message}$'):
        SweepSpec(cases=[Case(1.0, 5.0)], controllers=['c'], vary=vary).validated()


def test_the_sweep_command_refuses_a_model_ratio_of_zero_in_one_line(tmp_path):
    result = subprocess.run(['vdp', 'sweep', '--mu', '1', '--controllers', 'c',
                             '--variant', 'model_mu_ratio=0', '--out', str(tmp_path / 'o')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith(
        "model_mu_ratio: must be > 0, got '0'")
    assert not (tmp_path / 'o').exists()


def test_a_robustness_study_gives_the_converged_share_and_a_map_per_axis(tmp_path):
    import csv

    from vdp_bringup.analysis.report import write_report
    from vdp_bringup.sweep import sweep
    spec = SweepSpec(cases=[Case(10.0, 5.0)], controllers=['ff', 'ampc'], t_end=5.0,
                     variants=[{'delay_steps': 2}, {'model_mu_ratio': 1.3}])
    assert [name for name, *_ in spec.runs()] == [
        'ff_mu10_lam5', 'ampc_mu10_lam5', 'ff_mu10_lam5_delay_steps2',
        'ampc_mu10_lam5_delay_steps2', 'ff_mu10_lam5_model_mu_ratio1.3',
        'ampc_mu10_lam5_model_mu_ratio1.3']
    rows = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    # FF on a model 30% off at mu = 10 diverges near t = 4.9 s; the plant ends the run
    assert [r['status'] for r in rows] == ['finished'] * 4 + ['diverged', 'finished'], rows
    # and its index row says so: no error to measure, not converged
    assert (rows[4]['rms_last20'], rows[4]['vel_rms_last20'], rows[4]['converged']) == \
        ('inf', 'inf', 'False')
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 6 and not problems  # the diverged run is counted, not skipped
    assert {'converged_share.csv', 'robustness_map_delay_steps.png',
            'robustness_map_model_mu.png'} <= set(files)
    with open(tmp_path / 'report' / 'converged_share.csv', newline='') as stream:
        table = {row['perturbation']: row for row in csv.DictReader(stream)}
    assert list(table) == ['nominal', 'delay_steps=2', 'model_mu/mu=1.3']
    # A run that diverged holds in no study. In 5 s runs the last 20 s hold the AMPC's
    # start: x' misses by more than 5% of L there, and the runs fail before their force is
    # judged (this study has no C to judge it by: that would be '-').
    assert table['model_mu/mu=1.3']['FF'] == \
        "converged 0/1, holds 0/1 (worst -, x' -, force change - N, 1 diverged)"
    assert all(re.fullmatch(r"converged 1/1, holds 0/1 \(worst 0\.0\d+, x' 0\.\d+, force "
                            r"change \d+\.\d{3} N\)", table[name]['AMPC'])
               for name in table), table
    assert '## The robustness map' in (tmp_path / 'report' / 'report.md').read_text()


def test_a_sweep_with_a_diverged_run_exits_0_and_counts_it(tmp_path):
    result = subprocess.run(['vdp', 'sweep', '--mu', '10', '--controllers', 'ff', '--t-end',
                             '5', '--variant', 'model_mu_ratio=1.3', '--quiet', '--out',
                             str(tmp_path / 'o')], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip() == \
        f"sweep: 1 of 2 runs finished, 1 diverged; index {tmp_path / 'o'}/index.csv"
