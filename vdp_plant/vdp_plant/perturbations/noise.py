"""Sensor noise: Gaussian, of standard deviation noise_std on x and x', from a generator
seeded with noise_seed, so a noisy run is as reproducible as an ideal one."""

import numpy as np

from ..validation import check, whole_number
from .base import Perturbation, Setting


class SensorNoise(Perturbation):
    name = 'noise'
    stage = 'sensor'
    settings = (
        Setting('noise_std', 0.0, "std of Gaussian noise on the published x and x' (the true "
                'state then goes out on /vdp/true_state)', lambda v: check('noise_std', v),
                title='sensor noise std', robustness=True),
        Setting('noise_seed', 0, 'seed of the sensor noise',
                lambda v: whole_number('noise_seed', v)))

    # Samples drawn at once: numpy's generator gives a batch the numbers it gives one pair
    # at a time (tests/unit/test_perturbation_shapes.py), for ~0.2 us a step, not 2 us.
    BATCH = 1024

    def __init__(self, noise_std: float = 0.0, noise_seed: int = 0):
        self.std = check('noise_std', noise_std)
        self._rng = np.random.default_rng(int(noise_seed))
        self._drawn, self._next = [], 0

    @property
    def active(self) -> bool:
        return bool(self.std)

    def measure(self, t: float, x: float, v: float) -> tuple[float, float]:
        if self.std == 0.0:
            return x, v
        if self._next == len(self._drawn):
            self._drawn, self._next = self._rng.normal(0.0, self.std, (self.BATCH, 2)).tolist(), 0
        nx, nv = self._drawn[self._next]
        self._next += 1
        return x + nx, v + nv
