"""DPC inference: a controller node that answers each state with a trained policy's force,
evaluated in numpy.  By default the one conditioned policy (conditioned.py) for the node's
(mu, lam); `policy: per-case` takes the shipped policy trained for that case alone."""

from vdp_controllers.controller_node import ControllerNode
from vdp_controllers.laws import desired_trajectory
from vdp_controllers.learned_checkpoint import check_trained_step, outside_region
from vdp_plant.protocol import main_for
from vdp_plant.validation import check, one_of

from . import PARAMETERS, POLICIES
from .checkpoint import (
    CheckpointError,
    is_conditioned,
    load_inference,
    shipped_checkpoint,
    shipped_conditioned,
)


class DpcController(ControllerNode):
    controller = 'dpc'

    def make_force_law(self):
        values = self.declare(PARAMETERS)
        kind = one_of('policy', values['policy'], POLICIES)
        shipped = shipped_conditioned() if kind == 'conditioned' else \
            shipped_checkpoint(self.mu, self.lam)
        path = values['checkpoint'] or shipped
        dt = check('dt', values['dt'])
        self.policy, meta = load_inference(path, self.mu, self.lam)
        self.checkpoint = str(path)
        check_trained_step(path, meta, dt)
        if is_conditioned(meta):
            self.warn_outside(meta['case'])
        else:
            self.check_case(path, meta['case'])
        lam = self.lam
        return lambda t, x, v: self.policy(x, v, *desired_trajectory(t, lam))

    def check_case(self, path, case):
        if (case['mu'], case['lam']) != (self.mu, self.lam):
            raise CheckpointError(
                f"checkpoint: {path} was trained for mu={case['mu']:g}, L={case['lam']:g}, "
                f'not mu={self.mu:g}, L={self.lam:g}')

    def warn_outside(self, case):
        outside = outside_region(self.mu, self.lam, case)
        if outside:
            self.get_logger().warning(outside)

    def announce(self, **extra):
        super().announce(checkpoint=self.checkpoint, **extra)


main = main_for(DpcController)
