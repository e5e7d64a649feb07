"""FF: the idealized nonlinear feed-forward controller (paper eq. 16)."""

from vdp_plant.protocol import main_for

from .controller_node import ControllerNode
from .laws import make_control_law


class FeedforwardController(ControllerNode):
    controller = 'ff'

    def make_force_law(self):
        return make_control_law('ff', self.lam, self.mu)


main = main_for(FeedforwardController)
