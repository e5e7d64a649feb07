"""The direct backend's compiled steps (vdp_plant/compiled_steps.py): the paper's loop
computed by compiled twins of the nodes' own functions gives the bags of the loop the
nodes compute, and of the same run over DDS, message for message; where the loop is not
theirs, the nodes compute it; a persistent graph takes them once it has run COMPILED_AFTER
direct episodes."""

import math

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from helpers import assert_same_bag, raw_messages
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.direct import run_direct
from vdp_bringup.launcher.persistent import GraphWorker
from vdp_controllers.compiled_laws import ANSWERS, compiled_answer
from vdp_controllers.laws import LAWS, cooper2017_gains, desired_trajectory, make_control_law
from vdp_plant.bag import custom_data
from vdp_plant.compiled_steps import plant_twins
from vdp_plant.dynamics import diverged, rk4_step
from vdp_plant.topics import RUN_STATUS, STEP_TOPIC_TYPES

# The loop of the paper's study (5,000 steps: two blocks of rows of 4,096) and around it:
# every law, with and without sensor noise, other cases, starts and steps.
LOOPS = [dict(controller='c', noise_std=0.05, noise_seed=3, t_end=50.0),
         dict(controller='ff', t_end=20.0),
         dict(controller='fb', mu=2.0, lam=3.0, t_end=10.0, dt=0.005, gains='lqr'),
         dict(controller='c', noise_std=0.2, noise_seed=11, t_end=5.0, x0=(0.5, -1.0))]


def compiled_count(n_steps):
    """All steps but the first (the handshake leaves it), the first of each block of rows
    and the last, which the nodes compute."""
    return n_steps - 2 - (n_steps - 1) // 4096


def step_topics(bag):
    messages = raw_messages(bag)
    return {topic: messages[topic] for topic in (*STEP_TOPIC_TYPES, RUN_STATUS)
            if topic in messages}


def direct_run(bag, compiled, **fields):
    config = RunConfig(bag=str(bag), backend='direct', **fields)
    result = run_direct(config, compiled=compiled)
    assert result.status in ('finished', 'diverged'), result.summary()
    return custom_data(bag).get('vdp.stats.plant', {}).get('compiled_steps')


@pytest.mark.parametrize('fields', LOOPS, ids=lambda f: f['controller'] + str(f['t_end']))
def test_the_compiled_steps_give_the_nodes_bag(tmp_path, fields):
    assert direct_run(tmp_path / 'nodes', False, **fields) is None
    steps = direct_run(tmp_path / 'compiled', True, **fields)
    assert steps == compiled_count(round(fields['t_end'] / fields.get('dt', 0.01)))
    assert step_topics(tmp_path / 'compiled') == step_topics(tmp_path / 'nodes')


def test_the_compiled_study_run_is_the_dds_run(bag_path):
    """The Monte Carlo study's run (C, noise) compiled against the same run over DDS."""
    fields = dict(controller='c', noise_std=0.05, noise_seed=7, t_end=50.0)
    dds = RunConfig(bag=bag_path('dds'), composed=True, **fields)
    assert run(dds).ok
    assert direct_run(bag_path('direct'), True, **fields) == compiled_count(5000) == 4997
    assert_same_bag(bag_path('direct'), dds.bag)


def test_a_run_that_diverges_mid_block_is_the_nodes_run(tmp_path):
    """The compiled loop stops before the step whose state leaves state_bound: the plant
    node computes that one, and ends the run there as it would."""
    fields = dict(controller='ff', t_end=20.0, params={'plant': {'state_bound': 3.0}})
    for compiled in (False, True):
        direct_run(tmp_path / str(compiled), compiled, **fields)
    ours, theirs = step_topics(tmp_path / 'True'), step_topics(tmp_path / 'False')
    assert ours == theirs
    assert len(ours['/vdp/state']) == 57  # diverged after state 56, mid-block


@pytest.mark.parametrize('fields', [
    dict(controller='c', force_limit=30.0),  # an actuator stage
    dict(controller='c', disturbance='sine:0.8:1:2'),  # a load
    dict(controller='fb', quantization=0.001),  # a sensor stage other than the noise
    dict(controller='c', integrator='dopri5'),
    dict(controller='ff', params={'controller': {'step_delay': 0.0001}}),
    dict(controller='mpc'),
    dict(controller='c', switch_at=((1.0, 'ff'),)),
], ids=['force_limit', 'disturbance', 'quantization', 'dopri5', 'step_delay', 'mpc', 'switch'])
def test_a_loop_not_theirs_is_computed_by_the_nodes(tmp_path, fields):
    assert direct_run(tmp_path / 'compiled', True, t_end=2.0, **fields) is None
    direct_run(tmp_path / 'nodes', False, t_end=2.0, **fields)
    assert step_topics(tmp_path / 'compiled') == step_topics(tmp_path / 'nodes')


def test_the_twins_compute_what_their_functions_compute():
    """Bit for bit on states, forces and times across the loop's range, and beyond it."""
    rng = np.random.default_rng(5)
    rk4, is_diverged, _, _ = plant_twins()
    gains = cooper2017_gains()
    params = np.array([5.0, 1.0, gains.kp, gains.kd])
    for t, x, v, force in rng.normal(0.0, [30.0, 5.0, 20.0, 100.0], (2000, 4)):
        assert rk4(x, v, force, 1.3, 0.01) == rk4_step(x, v, force, 1.3, 0.01)
        for law in LAWS:
            want = make_control_law(law, 5.0, 1.0, gains)(t, x, v), desired_trajectory(t, 5.0)
            assert compiled_answer(law)(t, x, v, params) == want, law
    for state in ((1e6, 0.0), (1e6 + 1e-9, 0.0), (0.0, -2e6), (math.nan, 0.0), (0.0, math.inf)):
        assert is_diverged(*state, 1e6) == diverged(*state, 1e6)
    assert tuple(ANSWERS) == LAWS


def test_a_graph_takes_the_compiled_steps_once_it_has_run_compiled_after_direct_runs(tmp_path):
    graph = GraphWorker(compiled_after=2)
    try:
        compiled = []
        for i in range(3):
            config = RunConfig(bag=str(tmp_path / f'run{i}'), controller='c', t_end=1.0,
                               noise_std=0.05, noise_seed=i, backend='direct')
            assert graph.run(config).ok
            compiled.append(custom_data(config.bag)['vdp.stats.plant'].get('compiled_steps'))
        # A DDS run does not count.
        assert graph.run(RunConfig(bag=str(tmp_path / 'dds'), t_end=0.1)).ok
    finally:
        graph.close()
    assert compiled == [None, None, compiled_count(100)]
    direct_run(tmp_path / 'nodes', False, controller='c', t_end=1.0, noise_std=0.05,
               noise_seed=2)
    assert step_topics(tmp_path / 'run2') == step_topics(tmp_path / 'nodes')


def test_the_noise_ahead_is_the_noise_measure_adds():
    """`upcoming` and `skip`, however the compiled loop interleaves them with `measure`,
    give the samples one pair at a time gave."""
    from vdp_plant.perturbations import SensorNoise
    alone, mixed = SensorNoise(0.1, 4), SensorNoise(0.1, 4)
    want = [alone.measure(0.0, 0.0, 0.0) for _ in range(7000)]
    got = [mixed.measure(0.0, 0.0, 0.0) for _ in range(3)]
    for ahead, taken in ((2000, 2000), (500, 120), (4095, 4095), (10, 0), (3000, 77)):
        samples = mixed.upcoming(ahead)
        assert samples.shape == (ahead, 2)
        mixed.skip(taken)
        got += [tuple(pair) for pair in samples[:taken]]
        got += [mixed.measure(0.0, 0.0, 0.0) for _ in range(5)]
    assert_array_equal(np.array(got), np.array(want[:len(got)]))
    assert all(type(x) is float for pair in got[-5:] for x in pair)


def test_a_lone_direct_run_is_computed_by_the_nodes(bag_path):
    """`vdp run --backend direct` and `run()` never compile: one run cannot repay it."""
    config = RunConfig(bag=bag_path(), controller='c', t_end=1.0, backend='direct')
    assert run(config).ok
    assert 'compiled_steps' not in custom_data(config.bag)['vdp.stats.plant']


def test_no_node_command_or_worker_imports_numba_until_a_twin_is_made():
    import subprocess
    import sys
    modules = ('vdp_plant.plant_node', 'vdp_plant.recorder_node', 'vdp_controllers.c_node',
               'vdp_plant.computed_steps', 'vdp_bringup.worker', 'vdp_bringup.cli')
    code = f"import sys; import {', '.join(modules)}; print('numba' in sys.modules)"
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert done.stdout.strip() == 'False', done.stderr
