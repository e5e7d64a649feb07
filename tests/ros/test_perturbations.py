"""Perturbations (sensor noise, force disturbance, model mismatch): seeded, recorded, and
equal to the same perturbed loop computed directly."""

import numpy as np
import pytest

from helpers import raw_messages, step_payloads
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import Disturbance, SensorNoise
from vdp_plant.timebase import time_grid


def perturbed(bag, seed=3):
    return RunConfig(bag=bag, controller='c', t_end=5.0, noise_std=0.05, noise_seed=seed,
                     disturbance=('sine', 0.8, 1.0, 2.0), model_mu=1.5)


def test_perturbed_run_equals_the_perturbed_loop_computed_directly(bag_path):
    config = perturbed(bag_path())
    assert run(config).ok
    record = read_run(config.bag)
    law = make_control_law('c', 5.0, 1.5, resolve_gains('cooper2017', 1.5))
    want = simulate(law, time_grid(0.01, 5.0), 1.0, noise=SensorNoise(0.05, 3),
                    disturbance=Disturbance('sine', 0.8, 1.0, 2.0))
    assert np.max(np.abs(record.x - np.array(want.x))) <= 1e-12
    assert np.max(np.abs(record.force - np.array(want.force))) <= 1e-12
    assert record.counts['/vdp/true_state'] == 501
    assert 0.02 < np.std(record.x_measured - record.x) < 0.08
    info = record.run_info
    assert info['plant']['parameters']['mu'] == 1.0  # the mismatch: both mu are recorded
    assert info['controller']['parameters']['mu'] == 1.5
    assert info['plant']['parameters']['noise_seed'] == 3


def test_same_seed_same_bag_other_seed_other_bag(bag_path):
    configs = [perturbed(bag_path('a')), perturbed(bag_path('b')), perturbed(bag_path('c'), 4)]
    assert all(run(config).ok for config in configs)
    a, b, c = (raw_messages(config.bag) for config in configs)
    assert step_payloads(configs[0].bag) == step_payloads(configs[1].bag)
    assert a['/vdp/state'] != c['/vdp/state']
    assert a['/vdp/true_state'][0] == c['/vdp/true_state'][0]  # same start, other noise


def test_zero_perturbation_gives_the_unperturbed_bag_exactly(bag_path):
    plain = RunConfig(bag=bag_path('plain'), controller='fb', t_end=3.0)
    zero = RunConfig(bag=bag_path('zero'), controller='fb', t_end=3.0, noise_std=0.0,
                     noise_seed=9, disturbance=('step', 0.0, 1.0, 1.0))
    assert run(plain).ok and run(zero).ok
    assert step_payloads(plain.bag) == step_payloads(zero.bag)
    assert '/vdp/true_state' not in raw_messages(zero.bag)


def test_perturbation_sweep_and_its_robustness_table(tmp_path):
    import csv

    from vdp_bringup.analysis.report import write_report
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec, grid_from_mapping, sweep
    spec = grid_from_mapping({'mu': 1, 'lam': 5, 'controllers': ['ff', 'c'], 't_end': 3,
                              'vary': {'noise_std': [0, 0.05], 'gains': ['cooper2017', 'lqr']}},
                             'grid.yaml')
    names = [run[0] for run in spec.runs()]
    assert names == ['ff_mu1_lam5_noise_std0', 'c_mu1_lam5_noise_std0_gainscooper2017',
                     'c_mu1_lam5_noise_std0_gainslqr', 'ff_mu1_lam5_noise_std0.05',
                     'c_mu1_lam5_noise_std0.05_gainscooper2017',
                     'c_mu1_lam5_noise_std0.05_gainslqr']  # FF has no gains: run once
    rows = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    assert [r['status'] for r in rows] == ['finished'] * 6, rows
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 6 and not problems and 'robustness.png' in files
    with open(tmp_path / 'report' / 'robustness.csv', newline='') as stream:
        table = list(csv.DictReader(stream))
    assert sorted((r['controller'], r['variant']) for r in table) == sorted([
        ('FF', 'nominal'), ('FF', 'noise_std=0.05'), ('C', 'nominal'), ('C', 'gains=lqr'),
        ('C', 'noise_std=0.05'), ('C', 'noise_std=0.05 gains=lqr')])
    with open(tmp_path / 'report' / 'table4_relative_error.csv', newline='') as stream:
        assert len(list(csv.reader(stream))) == 3  # header, L = 5, mu = 1: nominal runs only
    with pytest.raises(ParameterError, match="vary: must be one of noise_std"):
        SweepSpec(cases=[Case(1.0, 5.0)], vary={'friction': [1]}).validated()


def direct_law(controller, model_mu):
    """The law a controller runs with its model of mu off the plant's (mu 1, L 5)."""
    from vdp_controllers.laws import desired_trajectory
    from vdp_controllers.mpc import MpcLaw
    from vdp_dpc.checkpoint import load, shipped_conditioned
    from vdp_dpc.inference import NumpyConditionedPolicy
    if controller == 'fb':  # its model is in its LQR gains (FB has no other)
        return make_control_law('fb', 5.0, model_mu, resolve_gains('lqr', model_mu))
    if controller == 'mpc':
        return MpcLaw(5.0, model_mu, 0.01)
    policy = NumpyConditionedPolicy.of(load(shipped_conditioned())[0], model_mu, 5.0)
    return lambda t, x, v: policy(x, v, *desired_trajectory(t, 5.0))


@pytest.mark.parametrize('controller', ['fb', 'mpc', 'dpc'])
def test_model_mu_is_the_model_every_law_with_one_computes_with(bag_path, controller):
    """docs/robustness.md: model_mu reaches FB (through its LQR gains, its only model), the
    MPC and the conditioned DPC (C, the AMPC, FF and PIDOC's feedback have tests of their
    own): each bag is the direct loop of the law built with mu 1.4 on the plant of mu 1."""
    config = RunConfig(bag=bag_path(), controller=controller, t_end=1.0, model_mu=1.4,
                       gains='lqr' if controller == 'fb' else 'cooper2017')
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    want = simulate(direct_law(controller, 1.4), time_grid(0.01, 1.0), 1.0)
    assert np.array_equal(record.force, want.force) and np.array_equal(record.x, want.x)
    assert record.run_info['controller']['parameters']['mu'] == 1.4


def test_model_mu_is_the_model_of_pidocs_feedback(bag_path):
    """mode 'feedback' on a plant of mu 3 that PIDOC models as mu 1 (its network is then
    mu 1's): F = a_p - 1 (1 - x_p^2) v_p + x_p - kd (v_p - v) - kp (x_p - x)."""
    config = RunConfig(bag=bag_path(), controller='pidoc', mu=3.0, t_end=1.0, model_mu=1.0,
                       params={'controller': {'mode': 'feedback'}})
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    gains = resolve_gains('cooper2017', 1.0)
    kp, kd = gains.kp, gains.kd
    xp, vp, ap, x, v = record.xp, record.vp, record.ap, record.x, record.v
    want = ap - 1.0 * (1.0 - xp ** 2) * vp + xp - kd * (vp - v) - kp * (xp - x)
    assert np.max(np.abs(record.force - want)) <= 1e-9
    plants = ap - 3.0 * (1.0 - xp ** 2) * vp + xp - kd * (vp - v) - kp * (xp - x)
    assert np.max(np.abs(record.force - plants)) > 1e-3  # the model made a difference
    assert record.run_info['controller']['checkpoint'].endswith('pidoc_mu1_lam5.pt')
