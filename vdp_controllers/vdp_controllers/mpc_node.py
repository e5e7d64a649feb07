"""MPC: nonlinear model-predictive control over the sampled plant (CasADi: SQP or IPOPT)."""

from vdp_plant.errors import ParameterError
from vdp_plant.protocol import main_for
from vdp_plant.validation import check, finite_number, one_of, whole_number

from .controller_node import ControllerNode
from .mpc import SOLVERS, MpcLaw, MpcSettings


class MpcController(ControllerNode):
    controller = 'mpc'

    def make_force_law(self):
        defaults = MpcSettings()
        dt = check('dt', self.parameter('dt', 0.01, "the loop's step, s: the MPC's model "
                                        'holds each force over it'))
        horizon = int(self.parameter('horizon', defaults.horizon, 'prediction horizon, steps '
                                     '(or blocks of hold_steps steps)'))
        if horizon < 1:
            raise ParameterError(f'horizon: must be a whole number of steps >= 1, '
                                 f'got {horizon!r}')
        settings = MpcSettings(
            horizon=horizon,
            hold_steps=whole_number('hold_steps', self.parameter(
                'hold_steps', defaults.hold_steps, 'steps each planned force is held (move '
                'blocking: a look-ahead of horizon x hold_steps steps)'), minimum=1),
            weight_x=finite_number('weight_x', self.parameter(
                'weight_x', defaults.weight_x, 'weight of (x - x_d)^2'), nonnegative=True),
            weight_v=finite_number('weight_v', self.parameter(
                'weight_v', defaults.weight_v, "weight of (x' - x_d')^2"), nonnegative=True),
            weight_force=finite_number('weight_force', self.parameter(
                'weight_force', defaults.weight_force, 'weight of F^2'), nonnegative=True),
            force_bound=finite_number('force_bound', self.parameter(
                'force_bound', defaults.force_bound, '|F| at most'), positive=True),
            solver=one_of('solver', self.parameter(
                'solver', defaults.solver, "'sqp' (CasADi's sqpmethod with qrqp) or 'ipopt'"),
                SOLVERS))
        self.law = self.make_law(dt, settings)
        return self.law

    def make_law(self, dt, settings, **loop):
        return MpcLaw(self.lam, self.mu, dt, settings, **loop)

    def run_stats(self):
        return self.law.stats.as_dict()


main = main_for(MpcController)
