"""The actuator between a controller's command and the plant: a delay of whole steps and a
force limit, the two non-idealities of a real loop's output side.

The command computed for the state at t_k acts over [t_{k+d}, t_{k+d+1}); until then the
actuator holds zero force.  What acts is clipped to |F| <= force_limit (0: no limit).  The
plant node and the direct loop apply the same `Actuator`, so a delayed, saturated run is as
reproducible, bit for bit, as the ideal one; `applied_forces` is the same rule on a whole
recorded command sequence, for the analysis.
"""

from collections import deque

import numpy as np

from .validation import check, whole_number


class Actuator:
    """One run's actuator: `apply(command)` once per step, in step order."""

    def __init__(self, delay_steps: int = 0, force_limit: float = 0.0):
        self.delay_steps = whole_number('delay_steps', delay_steps)
        self.force_limit = check('force_limit', force_limit)
        self._pending = deque([0.0] * self.delay_steps)

    @property
    def ideal(self) -> bool:
        return not self.delay_steps and not self.force_limit

    def pending(self) -> list[float]:
        """The forces that will act over the next `delay_steps` steps, in order: the
        commands sent that have yet to act, as the limit will let them."""
        return [self._limited(force) for force in self._pending]

    def apply(self, command: float) -> float:
        """The force that acts over this step, given this step's command."""
        if self.delay_steps:
            self._pending.append(command)
            command = self._pending.popleft()
        return self._limited(command)

    def _limited(self, force: float) -> float:
        limit = self.force_limit
        return min(max(force, -limit), limit) if limit else force


def applied_forces(commands, delay_steps: int = 0, force_limit: float = 0.0) -> np.ndarray:
    """The force that acted over each step, from the commands of steps 0, 1, ... in order."""
    commands = np.asarray(commands, dtype=float)
    delay_steps = whole_number('delay_steps', delay_steps)
    force_limit = check('force_limit', force_limit)
    applied = np.concatenate([np.zeros(min(delay_steps, len(commands))),
                              commands[:max(len(commands) - delay_steps, 0)]])
    return np.clip(applied, -force_limit, force_limit) if force_limit else applied
