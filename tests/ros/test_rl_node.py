"""The RL node over DDS: its bag is the gymnasium environment's rollout of the same policy,
bit for bit, on the ideal loop and on one with every perturbation the policy trained on;
a policy for another step is refused."""

import numpy as np
import pytest
import torch

from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_gym import ForcedVanDerPolEnv
from vdp_rl.checkpoint import load, save, shipped_checkpoint
from vdp_rl.inference import NumpyRlPolicy, rollout
from vdp_rl.policy import RlPolicy

PERTURBED = {'noise_std': 0.05, 'noise_seed': 3, 'delay_steps': 2, 'force_limit': 300.0}


@pytest.mark.parametrize('plant_mu, settings', [(4.0, {}), (5.2, PERTURBED)],
                         ids=['ideal', 'perturbed'])
def test_an_rl_run_is_the_environments_rollout_of_its_policy(bag_path, plant_mu, settings):
    mu, lam, t_end = 4.0, 5.0, 3.0  # a case off the paper's grid; the model off the plant
    config = RunConfig(bag=bag_path(), controller='rl', mu=plant_mu, model_mu=mu, lam=lam,
                       t_end=t_end, **settings)
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    policy = NumpyRlPolicy.of(load(shipped_checkpoint())[0], mu, lam)
    env = ForcedVanDerPolEnv(mu=mu, lam=lam, plant_mu=plant_mu, perturbations=settings,
                             t_end=t_end)
    want = rollout(policy, env)
    assert not want['diverged']
    # bit for bit: the same numpy policy on the same measured states
    assert np.array_equal(record.x, want['x']) and np.array_equal(record.v, want['v'])
    assert np.array_equal(record.applied[:-1], want['applied'])
    assert record.run_info['controller']['checkpoint'].endswith('rl_conditioned.pt')


def test_a_policy_given_by_parameter_runs_and_one_for_another_step_is_refused(bag_path,
                                                                           tmp_path):
    torch.manual_seed(1)
    mine = tmp_path / 'mine.pt'
    save(mine, RlPolicy(1, 8), {'case': {'dt': 0.01, 'mu_range': [1, 10], 'lam_range': [1, 9],
                                          'stiffness': 250.0}, 'architecture': [7, 8, 1]})
    config = RunConfig(bag=bag_path('mine'), controller='rl', t_end=1.0,
                       params={'controller': {'checkpoint': str(mine)}})
    assert run(config).ok
    want = rollout(NumpyRlPolicy.of(load(mine)[0], 1.0, 5.0), ForcedVanDerPolEnv(t_end=1.0))
    assert np.array_equal(read_run(config.bag).x, want['x'])
    result = run(RunConfig(bag=bag_path('refused'), controller='rl', t_end=1.0, dt=0.02))
    assert result.status == 'refused' and 'was trained for dt=0.01, not dt=0.02' in result.reason
