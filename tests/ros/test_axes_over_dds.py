"""The loop variables over DDS: each set on a run is read back from its bag as the same
variant; the true state is recorded under sensor noise however the noise was set (it used
to be only with --noise-std); sensor quantization, the new perturbation, equals its direct
loop bit for bit."""

import numpy as np
import pytest
from axis_samples import SAMPLES

from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.persistent import GraphWorker
from vdp_bringup.study import apply_variant
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.perturbations import Perturbations
from vdp_plant.timebase import time_grid

# The axes of the loop itself; the timing study's (a wall clock, a CPU load, a real-time
# priority, pinned CPUs) are read back in tests/ros/test_wall_clock.py, the native plant's
# in tests/ros/test_native_plant.py.
LOOP_AXES = [axis for axis in SAMPLES if axis not in
             ('clock', 'real_time_factor', 'composed', 'cpu_load', 'rt_priority', 'loop_cpus',
              'plant')]


@pytest.fixture(scope='module')
def worker():
    graph = GraphWorker()
    yield graph
    graph.close()


@pytest.mark.parametrize('axis', LOOP_AXES)
def test_every_loop_axis_set_on_a_run_is_read_back_from_its_bag(worker, tmp_path, axis):
    controller, value, want = SAMPLES[axis]
    config = apply_variant(RunConfig(bag=str(tmp_path / 'bag'), controller=controller,
                                     t_end=0.5), ((axis, value),))
    result = worker.run(config)
    assert result.ok, result.summary()
    assert analyze_bag(config.bag).variant == want


def noisy_c(bag, **settings):
    return RunConfig(bag=bag, controller='c', t_end=1.0, **settings)


def test_the_true_state_is_recorded_however_the_noise_was_set(bag_path, tmp_path):
    """--noise-std, --param plant.noise_std=0.1 and a parameter file give one bag: the
    analysis scores the true state, not the noisy measurement, in all three."""
    params_file = tmp_path / 'noise.yaml'
    params_file.write_text('/plant:\n  ros__parameters:\n    noise_std: 0.1\n')
    configs = [noisy_c(bag_path('option'), noise_std=0.1),
               noisy_c(bag_path('param'), params={'plant': {'noise_std': 0.1}}),
               noisy_c(bag_path('file'), params_files=(str(params_file),))]
    for config in configs:
        assert run(config).ok
    records = [read_run(config.bag) for config in configs]
    for record in records:
        assert record.counts['/vdp/true_state'] == 101
        assert np.array_equal(record.x, records[0].x)
        assert np.array_equal(record.x_measured, records[0].x_measured)
        assert not np.array_equal(record.x, record.x_measured)


def test_quantization_over_dds_equals_its_direct_loop_bit_for_bit(bag_path):
    config = RunConfig(bag=bag_path(), controller='c', t_end=3.0, quantization=0.05,
                       noise_std=0.01, noise_seed=2)
    assert run(config).ok
    record = read_run(config.bag)
    law = make_control_law('c', 5.0, 1.0, resolve_gains('cooper2017', 1.0))
    chain = Perturbations.from_settings({'quantization': 0.05, 'noise_std': 0.01,
                                         'noise_seed': 2})
    want = simulate(law, time_grid(0.01, 3.0), 1.0, perturbations=chain)
    for name in ('x', 'v', 'force'):
        assert np.array_equal(getattr(record, name), np.array(getattr(want, name))), name
    # What the controller saw: whole steps of 0.05, the nearest to the noisy state.
    assert np.array_equal(record.x_measured, np.round(record.x_measured / 0.05) * 0.05)
    assert np.max(np.abs(record.x_measured - record.x)) < 0.025 + 0.05
    assert record.counts['/vdp/true_state'] == 301
    assert analyze_bag(config.bag).variant == {'noise_std': 0.01, 'noise_seed': 2,
                                               'quantization': 0.05}
