"""FB: the linearized PD feedback controller with LQR gains (paper eq. 15)."""

from vdp_plant.protocol import main_for

from .controller_node import ControllerNode, declare_gains
from .laws import make_control_law


class FeedbackController(ControllerNode):
    controller = 'fb'

    def make_force_law(self):
        return make_control_law('fb', self.lam, self.mu, declare_gains(self))


main = main_for(FeedbackController)
