"""Whole runs over DDS: plant, controller and recorder as separate processes (or composed),
checked against the same closed loop computed directly with the pure functions."""

import threading

import numpy as np
import pytest

from helpers import step_payloads
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


def direct(config):
    gains = resolve_gains(config.gains, config.mu) if config.controller != 'ff' else None
    law = make_control_law(config.controller, config.lam, config.mu, gains)
    return simulate(law, time_grid(config.dt, config.t_end), config.mu, *config.x0,
                    integrator=config.integrator)


def check_run_equals_direct(config):
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    grid = time_grid(config.dt, config.t_end)
    n = grid.n_steps + 1
    assert result.steps == n
    assert record.counts['/vdp/state'] == record.counts['/vdp/command'] == n
    assert record.counts['/vdp/desired'] == record.counts['/clock'] == n
    assert np.array_equal(record.t, np.array([grid.t(k) for k in range(n)]))
    want = direct(config)
    for name in ('x', 'v', 'force'):
        assert np.max(np.abs(getattr(record, name) - np.array(getattr(want, name)))) <= 1e-12
    assert np.allclose(record.xd, config.lam * np.sin(record.t), atol=1e-12)
    assert record.status['state'] == 'finished'
    assert record.run_info['controller']['controller'] == config.controller
    assert record.run_info['plant']['parameters']['mu'] == config.mu
    if config.controller != 'ff':
        gains = resolve_gains(config.gains, config.mu)
        assert record.run_info['controller']['resolved_gains'] == {'kp': gains.kp, 'kd': gains.kd}
    return record


@pytest.mark.parametrize('controller', ['ff', 'fb', 'c'])
def test_paper_benchmark_case_over_dds_equals_the_direct_loop(bag_path, controller):
    check_run_equals_direct(RunConfig(bag=bag_path(), controller=controller, mu=1.0, lam=5.0))


def test_adaptive_integrator_and_other_case(bag_path):
    check_run_equals_direct(RunConfig(bag=bag_path(), controller='c', mu=3.0, lam=2.0, t_end=5.0,
                                      integrator='dopri5', x0=(0.5, -1.0), gains='lqr'))


def test_composed_mode_gives_the_same_bag_as_separate_processes(bag_path):
    separate = RunConfig(bag=bag_path('separate'), controller='c', t_end=10.0)
    composed = RunConfig(bag=bag_path('composed'), controller='c', t_end=10.0, composed=True)
    assert run(separate).ok and run(composed).ok
    assert step_payloads(separate.bag) == step_payloads(composed.bag)


def test_concurrent_runs_in_their_own_domains_match_runs_alone(bag_path):
    configs = [RunConfig(bag=bag_path('a'), controller='ff', mu=1.0, t_end=10.0),
               RunConfig(bag=bag_path('b'), controller='fb', mu=2.0, t_end=10.0)]
    results = [None, None]
    threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(configs[i])))
               for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert all(r.ok for r in results), [r.summary() for r in results]
    for i, config in enumerate(configs):
        alone = RunConfig(**{**config.__dict__, 'bag': bag_path(f'alone{i}')})
        assert run(alone).ok
        assert step_payloads(config.bag) == step_payloads(alone.bag)
