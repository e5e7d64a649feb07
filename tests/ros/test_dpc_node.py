"""The DPC node over DDS: its bag is the loop computed directly with the same policy, the
conditioned one by default (on the grid and off it, on a delayed and limited loop) or the
case's own; a policy for another case or step is refused."""

import numpy as np
import pytest

from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import desired_trajectory
from vdp_dpc.checkpoint import load, shipped_checkpoint, shipped_conditioned
from vdp_dpc.inference import NumpyConditionedPolicy, NumpyPolicy
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


def assert_run_is_the_direct_loop(config, policy, actuator=None):
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    want = simulate(lambda t, x, v: policy(x, v, *desired_trajectory(t, config.lam)),
                    time_grid(0.01, config.t_end), config.mu, actuator=actuator)
    assert np.array_equal(record.force, want.force)  # bit for bit: numpy in both
    assert np.array_equal(record.x, want.x) and np.array_equal(record.v, want.v)
    return record


def test_a_per_case_dpc_run_equals_the_loop_computed_directly(bag_path):
    config = RunConfig(bag=bag_path(), controller='dpc', mu=10.0, lam=5.0, t_end=3.0,
                       params={'controller': {'policy': 'per-case'}})
    record = assert_run_is_the_direct_loop(
        config, NumpyPolicy.of(load(shipped_checkpoint(10.0, 5.0))[0]))
    assert record.run_info['controller']['checkpoint'].endswith('dpc_mu10_lam5.pt')


@pytest.mark.parametrize('mu, lam, delay, limit', [(1.0, 5.0, 0, 0.0), (4.0, 5.0, 2, 300.0)])
def test_the_conditioned_policy_serves_a_case_off_the_grid(bag_path, mu, lam, delay, limit):
    config = RunConfig(bag=bag_path(), controller='dpc', mu=mu, lam=lam, t_end=3.0,
                       delay_steps=delay, force_limit=limit)
    policy = NumpyConditionedPolicy.of(load(shipped_conditioned())[0], mu, lam)
    record = assert_run_is_the_direct_loop(config, policy, Actuator(delay, limit))
    assert record.run_info['controller']['checkpoint'].endswith('dpc_conditioned.pt')


def test_a_policy_for_another_case_or_step_is_refused(bag_path):
    other = str(shipped_checkpoint(1.0, 5.0))
    result = run(RunConfig(bag=bag_path(), controller='dpc', mu=3.0, lam=5.0, t_end=1.0,
                           params={'controller': {'checkpoint': other}}))
    assert result.status == 'refused'
    assert f'checkpoint: {other} was trained for mu=1, L=5, not mu=3, L=5' in result.reason
    result = run(RunConfig(bag=bag_path(), controller='dpc', mu=4.0, lam=5.0, t_end=1.0,
                           params={'controller': {'policy': 'per-case'}}))
    assert result.status == 'refused' and 'dpc_mu4_lam5.pt' in result.reason  # none shipped
    result = run(RunConfig(bag=bag_path(), controller='dpc', t_end=1.0, dt=0.02))
    assert result.status == 'refused' and 'was trained for dt=0.01, not dt=0.02' in result.reason
