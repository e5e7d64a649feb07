"""The loop's delay: the command computed for the state at t_k acts over
[t_{k+d}, t_{k+d+1}); until then zero force acts."""

from collections import deque

from ..validation import whole_number
from .base import Perturbation, Setting


class Delay(Perturbation):
    name = 'delay'
    stage = 'actuator'
    settings = (Setting('delay_steps', 0, 'steps the command waits before it acts: the '
                        'command for t_k acts over [t_k+d, t_k+d+1), zero force before',
                        lambda v: whole_number('delay_steps', v), title='loop delay, steps',
                        robustness=True),)

    def __init__(self, delay_steps: int = 0):
        self.steps = whole_number('delay_steps', delay_steps)
        self.pending = deque([0.0] * self.steps)  # the commands yet to act, in order

    @property
    def active(self) -> bool:
        return bool(self.steps)

    def act(self, t: float, dt: float, force: float) -> float:
        if not self.steps:
            return force
        self.pending.append(force)
        return self.pending.popleft()
