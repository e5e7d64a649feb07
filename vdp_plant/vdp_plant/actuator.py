"""The actuator between a controller's command and the plant: a delay of whole steps and a
force limit, the two non-idealities of a real loop's output side.

The command computed for the state at t_k acts over [t_{k+d}, t_{k+d+1}); until then the
actuator holds zero force.  What acts is clipped to |F| <= force_limit (0: no limit).  The
plant node and the direct loop apply the same `Actuator`, so a delayed, saturated run is as
reproducible, bit for bit, as the ideal one; `applied_forces` is the same rule on a whole
recorded command sequence, for the analysis.
"""

import numpy as np

from .perturbations import Delay, ForceLimit
from .validation import check, whole_number


class Actuator:
    """One run's actuator, the delay then the limit (the perturbations' actuator stage):
    `apply(command)` once per step, in step order.  A controller that plans for the loop's
    actuator mirrors it with this (the adaptive MPC)."""

    def __init__(self, delay_steps: int = 0, force_limit: float = 0.0):
        self.delay = Delay(delay_steps)
        self.limit = ForceLimit(force_limit)
        self.delay_steps, self.force_limit = self.delay.steps, self.limit.limit

    @property
    def stages(self) -> tuple:
        """The two perturbations it is made of, in the order they act."""
        return self.delay, self.limit

    @property
    def ideal(self) -> bool:
        return not self.delay_steps and not self.force_limit

    def pending(self) -> list[float]:
        """The forces that will act over the next `delay_steps` steps, in order: the
        commands sent that have yet to act, as the limit will let them."""
        return [self.limit.act(0.0, 0.0, force) for force in self.delay.pending]

    def apply(self, command: float) -> float:
        """The force that acts over this step, given this step's command."""
        return self.limit.act(0.0, 0.0, self.delay.act(0.0, 0.0, command))


def applied_forces(commands, delay_steps: int = 0, force_limit: float = 0.0) -> np.ndarray:
    """The force that acted over each step, from the commands of steps 0, 1, ... in order."""
    commands = np.asarray(commands, dtype=float)
    delay_steps = whole_number('delay_steps', delay_steps)
    force_limit = check('force_limit', force_limit)
    applied = np.concatenate([np.zeros(min(delay_steps, len(commands))),
                              commands[:max(len(commands) - delay_steps, 0)]])
    return np.clip(applied, -force_limit, force_limit) if force_limit else applied
