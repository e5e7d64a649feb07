"""The MPC node over DDS: its bag is the loop computed directly with the same law."""

import numpy as np

from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.mpc import MpcLaw
from vdp_plant.bag import custom_data
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


def test_an_mpc_run_equals_the_loop_computed_directly(bag_path):
    config = RunConfig(bag=bag_path(), controller='mpc', mu=3.0, lam=5.0, t_end=3.0)
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    want = simulate(MpcLaw(5.0, 3.0, 0.01), time_grid(0.01, 3.0), 3.0)
    # The solvers (SQP, IPOPT for a rescue) are deterministic: the same warm-started solves
    # give the same forces.  Stated tolerance 1e-9 (the solvers' own is 1e-10); here it is
    # bit for bit.
    assert np.max(np.abs(record.force - np.array(want.force))) <= 1e-9
    assert np.max(np.abs(record.x - np.array(want.x))) <= 1e-9
    stats = custom_data(config.bag)['vdp.stats.controller']
    assert stats['solves'] == 301 and stats['fallbacks'] == 0
    assert 0 < stats['max_solve_s'] < 1.0


def test_bad_mpc_parameters_are_refused_by_the_node(bag_path):
    result = run(RunConfig(bag=bag_path(), controller='mpc', t_end=1.0,
                           params={'controller': {'horizon': 0}}))
    assert result.status == 'refused'
    assert 'horizon: must be a whole number of steps >= 1, got 0' in result.reason
