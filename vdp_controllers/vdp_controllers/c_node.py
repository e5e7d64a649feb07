"""C: feed-forward plus linearized feedback (paper eq. 17)."""

from vdp_plant.protocol import main_for

from .controller_node import ControllerNode, declare_gains
from .laws import make_control_law


class CombinedController(ControllerNode):
    controller = 'c'

    def make_force_law(self):
        return make_control_law('c', self.lam, self.mu, declare_gains(self))


main = main_for(CombinedController)
