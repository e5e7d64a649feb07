"""Perturbations as pure functions: disturbance shapes, seeded noise, sweep variants."""

import numpy as np
import pytest

from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import Disturbance, SensorNoise


def test_disturbance_shapes():
    dt = 0.01
    t = np.arange(0, 1001) * dt
    step = Disturbance('step', 0.5, 2.0)
    assert [step.force(x, dt) for x in (1.99, 2.0, 9.0)] == [0.0, 0.5, 0.5]
    impulse = Disturbance('impulse', 3.0, 2.0)
    assert sum(impulse.force(x, dt) * dt for x in t) == pytest.approx(3.0)
    sine = Disturbance('sine', 2.0, 1.0, 3.0)
    assert sine.force(1.5, dt) == pytest.approx(2.0 * np.sin(1.5))
    assert Disturbance().force(5.0, dt) == 0.0
    with pytest.raises(ParameterError, match="disturbance: must be one of none, step"):
        Disturbance('kick')


def test_noise_is_seeded():
    a, b, c = SensorNoise(0.1, 1), SensorNoise(0.1, 1), SensorNoise(0.1, 2)
    first = [a.measure(0.0, 0.0, 0.0) for _ in range(3)]
    assert first == [b.measure(0.0, 0.0, 0.0) for _ in range(3)]
    assert first != [c.measure(0.0, 0.0, 0.0) for _ in range(3)]
    assert SensorNoise(0.0, 5).measure(0.0, 1.5, -2.0) == (1.5, -2.0)


def test_noise_drawn_in_batches_is_the_noise_drawn_a_step_at_a_time():
    """The generator's numbers, bit for bit, as one pair a step gave them before batches
    (over three batches), so that bags recorded before are recorded again the same."""
    import numpy as np
    for seed in (0, 3, 12345):
        noise, rng = SensorNoise(0.05, seed), np.random.default_rng(seed)
        steps = 3 * SensorNoise.BATCH + 5
        got = [noise.measure(0.0, 1.0, -2.0) for _ in range(steps)]
        want = []
        for _ in range(steps):
            nx, nv = rng.normal(0.0, 0.05, 2)
            want.append((1.0 + float(nx), -2.0 + float(nv)))
        assert got == want


def test_each_distinct_run_once():
    from vdp_bringup.study import Case
    from vdp_bringup.sweep import SweepSpec
    spec = SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff', 'c', 'pidoc'],
                     vary={'gains': ['cooper2017', 'lqr'], 'mode': ['feedforward', 'feedback']})
    assert [run[0] for run in spec.runs()] == [
        'ff_mu1_lam5', 'c_mu1_lam5_gainscooper2017', 'pidoc_mu1_lam5_modefeedforward',
        'pidoc_mu1_lam5_gainscooper2017_modefeedback', 'c_mu1_lam5_gainslqr',
        'pidoc_mu1_lam5_gainslqr_modefeedback']  # no gains for FF, nor for PIDOC feedforward
