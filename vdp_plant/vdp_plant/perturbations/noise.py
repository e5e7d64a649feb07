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
        self._take(np.empty((0, 2)))
        self._upcoming = self._batch

    @property
    def active(self) -> bool:
        return bool(self.std)

    def measure(self, t: float, x: float, v: float) -> tuple[float, float]:
        if self.std == 0.0:
            return x, v
        if self._next == len(self._drawn):
            self._take(self._rng.normal(0.0, self.std, (self.BATCH, 2)))
        nx, nv = self._drawn[self._next]
        self._next += 1
        return x + nx, v + nv

    def _take(self, samples: np.ndarray) -> None:
        """The samples to add next: an array, and its rows as lists (`measure` reads a list
        in ~0.1 us, an array's row in ~1 us)."""
        self._batch, self._drawn, self._next = samples, samples.tolist(), 0

    def upcoming(self, n: int) -> np.ndarray:
        """The next `n` samples (n x 2) that `measure` would add, not yet taken (`skip`
        takes them): what the compiled loop adds (compiled_steps.py)."""
        rest = self._batch[self._next:]
        batches = -(-max(n - len(rest), 0) // self.BATCH)
        if batches:  # drawn as `measure` would draw them, one batch after the other
            rest = np.concatenate([rest, self._rng.normal(0.0, self.std,
                                                          (batches * self.BATCH, 2))])
        self._upcoming = rest
        return rest[:n]

    def skip(self, n: int) -> None:
        """Take the first `n` samples of the last `upcoming`, as `measure` would."""
        self._take(self._upcoming[n:])
