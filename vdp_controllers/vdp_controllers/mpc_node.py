"""MPC: nonlinear model-predictive control over the sampled plant (CasADi: SQP or IPOPT)."""

from vdp_plant.errors import ParameterError
from vdp_plant.protocol import main_for
from vdp_plant.validation import check, finite_number, one_of, whole_number

from .controller_node import ControllerNode
from .mpc import SOLVERS, MpcLaw, MpcSettings
from .parameters import MPC
from .state_filter import StateFilter


class MpcController(ControllerNode):
    controller = 'mpc'

    def make_force_law(self):
        values = self.declare(MPC)
        dt = check('dt', values['dt'])
        horizon = int(values['horizon'])
        if horizon < 1:
            raise ParameterError(f'horizon: must be a whole number of steps >= 1, '
                                 f'got {horizon!r}')
        settings = MpcSettings(
            horizon=horizon,
            hold_steps=whole_number('hold_steps', values['hold_steps'], minimum=1),
            weight_x=finite_number('weight_x', values['weight_x'], nonnegative=True),
            weight_v=finite_number('weight_v', values['weight_v'], nonnegative=True),
            weight_force=finite_number('weight_force', values['weight_force'],
                                       nonnegative=True),
            weight_rate=finite_number('weight_rate', values['weight_rate'], nonnegative=True),
            force_bound=finite_number('force_bound', values['force_bound'], positive=True),
            solver=one_of('solver', values['solver'], SOLVERS))
        state_filter = StateFilter(dt, values['measurement_noise'], values['process_noise'],
                                   values['disturbance_noise'])
        self.law = self.make_law(dt, settings, state_filter=state_filter)
        return self.law

    def make_law(self, dt, settings, **loop):
        return MpcLaw(self.lam, self.mu, dt, settings, **loop)

    def run_stats(self):
        return self.law.stats.as_dict()


main = main_for(MpcController)
