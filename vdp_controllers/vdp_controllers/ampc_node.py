"""AMPC: the MPC made for a loop that is not ideal.  It estimates mu online from the measured
states (mu_estimation.py), starting from its model `mu`, predicts with the estimate, and
plans for the loop's actuator: the `delay_steps` its commands wait and the `force_limit`
they are clipped to.  Its estimate of each step goes out on /vdp/mu_estimate."""

from vdp_plant.protocol import STEP_QOS, copy_stamp, main_for, message_type
from vdp_plant.topics import MU_ESTIMATE
from vdp_plant.validation import check, whole_number

from .mpc_node import MpcController
from .mu_estimation import MuEstimator
from .parameters import AMPC


class AdaptiveMpcController(MpcController):
    controller = 'ampc'

    def make_force_law(self):
        values = self.declare(AMPC)
        self.loop_knowledge = {
            'delay_steps': whole_number('delay_steps', values['delay_steps']),
            'force_limit': check('force_limit', values['force_limit'])}
        # checked by MuEstimator, in make_law
        self.estimator_settings = {name: values[f'estimator_{name}']
                                   for name in ('window', 'forgetting', 'prior_weight')}
        return super().make_force_law()

    def make_law(self, dt, settings, **loop):
        estimator = MuEstimator(self.mu, dt, **self.estimator_settings)
        return super().make_law(dt, settings, estimator=estimator, **loop,
                                **self.loop_knowledge)

    def extra_outgoing(self):
        self.estimate_pub = self.create_publisher(message_type(MU_ESTIMATE), MU_ESTIMATE,
                                                  STEP_QOS)
        self.estimate_msg = message_type(MU_ESTIMATE)(name=['mu'], position=[0.0])
        return [(self.estimate_pub, self.estimate_msg)]

    def fill_messages(self, stamp, t, force):
        super().fill_messages(stamp, t, force)
        copy_stamp(stamp, self.estimate_msg.header.stamp)
        self.estimate_msg.position[0] = self.law.mu_estimate

    def run_stats(self):
        return {**super().run_stats(), 'final_mu_estimate': self.law.mu_estimate}


main = main_for(AdaptiveMpcController)
