"""The DPC node over DDS: its bag is the loop computed directly with the same policy."""

import numpy as np
from vdp_dpc.checkpoint import load, shipped_checkpoint
from vdp_dpc.policy import NumpyPolicy

from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import desired_trajectory
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


def test_a_dpc_run_equals_the_loop_computed_directly(bag_path):
    config = RunConfig(bag=bag_path(), controller='dpc', mu=10.0, lam=5.0, t_end=3.0)
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    policy = NumpyPolicy(load(shipped_checkpoint(10.0, 5.0))[0])
    want = simulate(lambda t, x, v: policy(x, v, *desired_trajectory(t, 5.0)),
                    time_grid(0.01, 3.0), 10.0)
    assert np.array_equal(record.force, want.force)  # bit for bit: numpy in both
    assert np.array_equal(record.x, want.x) and np.array_equal(record.v, want.v)
    assert record.run_info['controller']['checkpoint'].endswith('dpc_mu10_lam5.pt')


def test_a_policy_for_another_case_or_step_is_refused(bag_path):
    other = str(shipped_checkpoint(1.0, 5.0))
    result = run(RunConfig(bag=bag_path(), controller='dpc', mu=3.0, lam=5.0, t_end=1.0,
                           params={'controller': {'checkpoint': other}}))
    assert result.status == 'refused'
    assert f'checkpoint: {other} was trained for mu=1, L=5, dt=0.01, not mu=3, L=5, ' \
        'dt=0.01' in result.reason
    result = run(RunConfig(bag=bag_path(), controller='dpc', t_end=1.0, dt=0.02))
    assert result.status == 'refused' and 'not mu=1, L=5, dt=0.02' in result.reason
