"""Perturbations of the loop, applied by the plant: sensor noise on the published state
and a force disturbance added to the commanded force.  Pure and seeded, so a perturbed
run is as reproducible as an unperturbed one, and zero perturbation changes nothing."""

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .validation import finite_number, one_of

DISTURBANCES = ('none', 'step', 'impulse', 'sine')
_EPS_S = 1e-12


@dataclass(frozen=True)
class Disturbance:
    """A force added to the command: 'step' (amplitude from `start` on), 'impulse' (an
    impulse of size `amplitude`, N s, spread over the step that contains `start`) or 'sine'
    (amplitude sin(frequency (t - start)) from `start` on)."""

    kind: str = 'none'
    amplitude: float = 0.0
    start: float = 0.0
    frequency: float = 1.0

    def __post_init__(self):
        one_of('disturbance', self.kind, DISTURBANCES)
        finite_number('disturbance_amplitude', self.amplitude)
        finite_number('disturbance_start', self.start, nonnegative=True)
        finite_number('disturbance_frequency', self.frequency)

    def force(self, t: float, dt: float) -> float:
        """The disturbance held over the step [t, t + dt)."""
        if self.kind == 'none' or t < self.start - _EPS_S:
            return 0.0
        if self.kind == 'step':
            return self.amplitude
        if self.kind == 'impulse':
            return self.amplitude / dt if t < self.start + dt - _EPS_S else 0.0
        return self.amplitude * math.sin(self.frequency * (t - self.start))


class SensorNoise:
    """Gaussian noise of standard deviation `std` on x and x', from a seeded generator."""

    def __init__(self, std: float = 0.0, seed: int = 0):
        self.std = finite_number('noise_std', std, nonnegative=True)
        self._rng = np.random.default_rng(int(seed))

    def measure(self, x: float, v: float) -> tuple[float, float]:
        if self.std == 0.0:
            return x, v
        nx, nv = self._rng.normal(0.0, self.std, 2)
        return x + float(nx), v + float(nv)


def parse_disturbance(text: str) -> tuple[str, float, float, float]:
    """'step:0.5:20' -> ('step', 0.5, 20.0, 1.0): KIND:AMPLITUDE[:START[:FREQUENCY]]."""
    parts = str(text).split(':')
    if parts[0] not in DISTURBANCES or not 1 <= len(parts) <= 4:
        raise ParameterError(f"disturbance: must be KIND:AMPLITUDE[:START[:FREQUENCY]] with KIND "
                             f"one of {', '.join(DISTURBANCES)}, got {text!r}")
    numbers = [finite_number('disturbance', part) for part in parts[1:]]
    amplitude, start, frequency = (numbers + [0.0, 0.0, 1.0][len(numbers):])[:3]
    return parts[0], amplitude, start, frequency
