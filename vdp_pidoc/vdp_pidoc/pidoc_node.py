"""PIDOC inference: a controller node that makes the plant follow a trained network.

At each state it evaluates the network trajectory x_p(t) (published on
/vdp/reference) and commands F = x_p'' - mu (1 - x_p^2) x_p' + x_p, the
idealized inverse dynamics of the learned trajectory ('feedforward', the
paper's PIDOC), optionally plus the FB law toward x_p ('feedback').
"""

from std_msgs.msg import String

from vdp_controllers.controller_node import (
    ControllerNode,
    declare_gains,
    fill_trajectory_point,
    trajectory_message,
)
from vdp_controllers.laws import inverse_dynamics_force, pd_force
from vdp_plant.protocol import STEP_QOS, main_for, message_type, parse_json_message
from vdp_plant.topics import REFERENCE, RUN_INFO
from vdp_plant.validation import one_of

from . import MODES, PARAMETERS
from .checkpoint import CheckpointError, load_inference, shipped_checkpoint
from .inference import ReferenceTrajectory


class PidocController(ControllerNode):
    controller = 'pidoc'

    def __init__(self, **node_options):
        super().__init__(**node_options)
        self.latched_subscription(String, RUN_INFO, self.on_run_info)

    def make_force_law(self):
        values = self.declare(PARAMETERS)
        path = values['checkpoint'] or shipped_checkpoint(self.mu, self.lam)
        self.mode = one_of('mode', values['mode'], MODES)
        gains = declare_gains(self)
        if self.mode == 'feedforward':
            self.gains = None  # declared for the command line's sake, but not used
        network, meta = load_inference(path)
        case = meta['case']
        if (case['mu'], case['lam']) != (self.mu, self.lam):
            raise CheckpointError(f"checkpoint: {path} was trained for mu={case['mu']:g}, "
                                  f"L={case['lam']:g}, not mu={self.mu:g}, L={self.lam:g}")
        self.span = float(case['t_end'])
        self.checkpoint = str(path)
        self.reference = ReferenceTrajectory(network, case['dt'], self.span)
        self.reference_pub = self.create_publisher(message_type(REFERENCE), REFERENCE,
                                                   STEP_QOS)
        self.reference_msg = trajectory_message()
        mu = self.mu
        # The law keeps the point it looked up: fill_messages() publishes it.
        if self.mode == 'feedforward':
            def feedforward(t, x, v):
                self.point = self.reference(t)
                return inverse_dynamics_force(*self.point, mu)
            return feedforward

        def with_feedback(t, x, v):
            self.point = xp, vp, ap = self.reference(t)
            return inverse_dynamics_force(xp, vp, ap, mu) + pd_force(xp, vp, x, v, gains.kp,
                                                                     gains.kd)
        return with_feedback

    def extra_outgoing(self):
        return [(self.reference_pub, self.reference_msg)]

    def refuse_beyond_span(self, t_end):
        if t_end > self.span * (1 + 1e-12):
            self.finish(2, f't_end: the run lasts {t_end:g} s, but the PIDOC network '
                        f'{self.checkpoint} was trained on [0, {self.span:g}] s only')
            return True
        return False

    def on_run_info(self, msg):
        info = parse_json_message(msg)
        if info and info.get('role') == 'plant':
            self.refuse_beyond_span(float(info['parameters'].get('t_end', 0.0)))

    def accepts(self, t):
        return not self.refuse_beyond_span(t)

    def fill_messages(self, stamp, t, force):
        fill_trajectory_point(self.reference_msg, stamp, self.point)
        super().fill_messages(stamp, t, force)

    def announce(self, **extra):
        super().announce(checkpoint=self.checkpoint, mode=self.mode, **extra)


main = main_for(PidocController)
