"""Sensor quantization: the measured x and x' rounded to the nearest multiple of a step,
as an encoder or an ADC reports them (round half to even).  After the noise: the sensor
quantizes what it senses."""

from ..validation import finite_number
from .base import Perturbation, Setting


def _step(value):
    return finite_number('quantization', value, nonnegative=True)


class Quantization(Perturbation):
    name = 'quantization'
    stage = 'sensor'
    settings = (Setting('quantization', 0.0, "step the measured x and x' are rounded to "
                        '(0: none)', _step, title='sensor quantization step'),)

    def __init__(self, quantization: float = 0.0):
        self.step = _step(quantization)

    @property
    def active(self) -> bool:
        return bool(self.step)

    def measure(self, t: float, x: float, v: float) -> tuple[float, float]:
        q = self.step
        return round(x / q) * q, round(v / q) * q
