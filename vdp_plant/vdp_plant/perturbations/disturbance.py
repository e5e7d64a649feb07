"""A force disturbance added at the plant, after the actuator: 'step' (amplitude from
`start` on), 'impulse' (an impulse of size `amplitude`, N s, spread over the step that
contains `start`) or 'sine' (amplitude sin(frequency (t - start)) from `start` on).  One
axis, KIND:AMPLITUDE[:START[:FREQUENCY]], of four plant parameters."""

import math

from ..errors import ParameterError
from ..validation import finite_number, one_of
from .base import Axis, Perturbation, Setting

DISTURBANCES = ('none', 'step', 'impulse', 'sine')
_EPS_S = 1e-12
NONE = ('none', 0.0, 0.0, 1.0)


def parse_disturbance(text) -> tuple[str, float, float, float]:
    """'step:0.5:20' -> ('step', 0.5, 20.0, 1.0): KIND:AMPLITUDE[:START[:FREQUENCY]]; a
    tuple of the four is taken as it is, checked."""
    if isinstance(text, (tuple, list)):
        return Disturbance(*text).values
    parts = str(text).split(':')
    if parts[0] not in DISTURBANCES or not 1 <= len(parts) <= 4:
        raise ParameterError(f"disturbance: must be KIND:AMPLITUDE[:START[:FREQUENCY]] with KIND "
                             f"one of {', '.join(DISTURBANCES)}, got {text!r}")
    numbers = [finite_number('disturbance', part) for part in parts[1:]]
    amplitude, start, frequency = (numbers + [0.0, 0.0, 1.0][len(numbers):])[:3]
    return parts[0], amplitude, start, frequency


def disturbance_text(values) -> str:
    kind, *numbers = values
    return ':'.join([kind, *(f'{float(n):g}' for n in numbers)])


class Disturbance(Perturbation):
    name = 'disturbance'
    stage = 'load'
    settings = (
        Setting('disturbance', 'none', f"force disturbance: {', '.join(DISTURBANCES)}",
                lambda v: one_of('disturbance', v, DISTURBANCES)),
        Setting('disturbance_amplitude', 0.0, 'size of the disturbance (N, or N s for an '
                'impulse)', lambda v: finite_number('disturbance_amplitude', v)),
        Setting('disturbance_start', 0.0, 'time the disturbance starts, s',
                lambda v: finite_number('disturbance_start', v, nonnegative=True)),
        Setting('disturbance_frequency', 1.0, 'angular frequency of a sine, rad/s',
                lambda v: finite_number('disturbance_frequency', v)))
    axes = (Axis('disturbance', NONE, 'force disturbance: step, impulse or sine, e.g. '
                 'step:0.5:20', parse_disturbance, metavar='KIND:AMPLITUDE[:START[:FREQUENCY]]',
                 text=disturbance_text, title='disturbance amplitude',
                 size=lambda values: float(values[1])),)

    def __init__(self, disturbance: str = 'none', disturbance_amplitude: float = 0.0,
                 disturbance_start: float = 0.0, disturbance_frequency: float = 1.0):
        self.kind = one_of('disturbance', disturbance, DISTURBANCES)
        self.amplitude = finite_number('disturbance_amplitude', disturbance_amplitude)
        self.start = finite_number('disturbance_start', disturbance_start, nonnegative=True)
        self.frequency = finite_number('disturbance_frequency', disturbance_frequency)

    @property
    def values(self) -> tuple[str, float, float, float]:
        return self.kind, self.amplitude, self.start, self.frequency

    @property
    def active(self) -> bool:
        return self.kind != 'none' and bool(self.amplitude)

    def force(self, t: float, dt: float) -> float:
        """The disturbance held over the step [t, t + dt)."""
        if self.kind == 'none' or t < self.start - _EPS_S:
            return 0.0
        if self.kind == 'step':
            return self.amplitude
        if self.kind == 'impulse':
            return self.amplitude / dt if t < self.start + dt - _EPS_S else 0.0
        return self.amplitude * math.sin(self.frequency * (t - self.start))

    def act(self, t: float, dt: float, force: float) -> float:
        return force + self.force(t, dt)

    @classmethod
    def settings_from_axes(cls, values):
        return dict(zip((s.name for s in cls.settings),
                        parse_disturbance(values.get('disturbance', NONE)), strict=True))

    @classmethod
    def axes_from_settings(cls, settings):
        return {'disturbance': cls.from_settings(settings).values}
