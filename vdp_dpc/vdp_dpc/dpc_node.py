"""DPC inference: a controller node that answers each state with a trained policy's force,
F = pi(x, x', x_d, x_d', x_d''), evaluated in numpy."""

from vdp_controllers.controller_node import ControllerNode
from vdp_controllers.laws import desired_trajectory
from vdp_plant.protocol import main_for
from vdp_plant.validation import check

from .checkpoint import CheckpointError, load, shipped_checkpoint
from .policy import NumpyPolicy


class DpcController(ControllerNode):
    controller = 'dpc'

    def make_force_law(self):
        path = self.parameter('checkpoint', '', "DPC checkpoint; '' takes the shipped policy "
                              'for (mu, lam)') or shipped_checkpoint(self.mu, self.lam)
        dt = check('dt', self.parameter('dt', 0.01, "the loop's step, s: the policy was "
                                        'trained with the force held over it'))
        policy, meta = load(path)
        case = meta['case']
        if (case['mu'], case['lam'], case['dt']) != (self.mu, self.lam, dt):
            raise CheckpointError(
                f"checkpoint: {path} was trained for mu={case['mu']:g}, L={case['lam']:g}, "
                f"dt={case['dt']:g}, not mu={self.mu:g}, L={self.lam:g}, dt={dt:g}")
        self.checkpoint = str(path)
        self.policy, lam = NumpyPolicy(policy), self.lam
        return lambda t, x, v: self.policy(x, v, *desired_trajectory(t, lam))

    def announce(self, **extra):
        super().announce(checkpoint=self.checkpoint, **extra)


main = main_for(DpcController)
