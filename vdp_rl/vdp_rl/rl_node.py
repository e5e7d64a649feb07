"""RL inference: a controller node that answers each state with the trained SAC policy's
deterministic force for the node's (mu, lam), evaluated in numpy (inference.py)."""

from vdp_controllers.controller_node import ControllerNode
from vdp_controllers.learned_checkpoint import check_trained_step, outside_region
from vdp_plant.protocol import main_for
from vdp_plant.validation import check

from . import PARAMETERS
from .checkpoint import load_inference, shipped_checkpoint


class RlController(ControllerNode):
    controller = 'rl'

    def make_force_law(self):
        values = self.declare(PARAMETERS)
        path = values['checkpoint'] or shipped_checkpoint()
        dt = check('dt', values['dt'])
        policy, meta = load_inference(path, self.mu, self.lam)
        self.checkpoint = str(path)
        check_trained_step(path, meta, dt)
        outside = outside_region(self.mu, self.lam, meta['case'])
        if outside:
            self.get_logger().warning(outside)
        return policy

    def announce(self, **extra):
        super().announce(checkpoint=self.checkpoint, **extra)


main = main_for(RlController)
