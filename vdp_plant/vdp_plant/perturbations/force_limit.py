"""The actuator's force limit: what acts is clipped to |F| <= force_limit (0: no limit)."""

from ..validation import check
from .base import Perturbation, Setting


class ForceLimit(Perturbation):
    name = 'force_limit'
    stage = 'actuator'
    settings = (Setting('force_limit', 0.0, 'the actuator clips the force to |F| <= this '
                        '(0: no limit)', lambda v: check('force_limit', v),
                        title='force limit, N (0: none)', robustness=True),)

    def __init__(self, force_limit: float = 0.0):
        self.limit = check('force_limit', force_limit)

    @property
    def active(self) -> bool:
        return bool(self.limit)

    def act(self, t: float, dt: float, force: float) -> float:
        limit = self.limit
        return min(max(force, -limit), limit) if limit else force
