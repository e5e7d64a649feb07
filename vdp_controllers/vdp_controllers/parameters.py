"""The parameters of the built-in controllers' nodes, declared once: each node declares
its own from here (LoopNode.declare), and the launcher's parameter catalogue reads the same
tables (vdp_bringup/controllers.py names each controller's).  Without rclpy."""

from vdp_plant.parameters import Parameter

from .mpc import MpcSettings
from .mu_estimation import MuEstimator
from .state_filter import StateFilter

# Every controller node's.
COMMON = {
    'lam': Parameter(5.0, 'amplitude L of the desired trajectory x_d = L sin t'),
    'mu': Parameter(1.0, "the controller's model of the plant's mu (>= 0)"),
    'step_delay': Parameter(0.0, 'artificial delay per step, s (fault injection: a slow '
                            'controller)'),
}

# The FB law's gains (FB, C, PIDOC).
GAINS = {
    'gains': Parameter('cooper2017', "feedback gains: 'cooper2017' (the paper's Simulink "
                       "LQR), 'lqr' (textbook LQR at the model's mu, with q and r) or "
                       "'manual' (kp, kd)"),
    'kp': Parameter(0.0, "Kp of eq. 15 when gains is 'manual'"),
    'kd': Parameter(0.0, "Kd of eq. 15 when gains is 'manual'"),
    'q': Parameter([1.0, 1.0], "diagonal of the LQR state weight when gains is 'lqr'"),
    'r': Parameter(1.0, "LQR control weight when gains is 'lqr'"),
}

_MPC_DEFAULTS = MpcSettings()
MPC = {
    'dt': Parameter(0.01, "the loop's step, s: the MPC's model holds each force over it"),
    'horizon': Parameter(_MPC_DEFAULTS.horizon, 'prediction horizon, steps (or blocks of '
                         'hold_steps steps)'),
    'hold_steps': Parameter(_MPC_DEFAULTS.hold_steps, 'steps each planned force is held '
                            '(move blocking: a look-ahead of horizon x hold_steps steps)'),
    'weight_x': Parameter(_MPC_DEFAULTS.weight_x, 'weight of (x - x_d)^2'),
    'weight_v': Parameter(_MPC_DEFAULTS.weight_v, "weight of (x' - x_d')^2"),
    'weight_force': Parameter(_MPC_DEFAULTS.weight_force, 'weight of F^2'),
    'weight_rate': Parameter(_MPC_DEFAULTS.weight_rate, "weight of the squared change of F "
                             "a step beyond the feed-forward force's (0: none)"),
    'measurement_noise': Parameter(StateFilter.measurement_noise, "std of the noise on "
                                   "measured x and x' its Kalman filter assumes (0: plans from "
                                   "each measurement as is; a run tells it the plant's "
                                   "noise_std)"),
    'process_noise': Parameter(StateFilter.process_noise, "std of the model's error on x' a "
                               "step its Kalman filter allows"),
    'disturbance_noise': Parameter(StateFilter.disturbance_noise, "std of the change a step "
                                   "of the disturbance force its Kalman filter estimates, N"),
    'force_bound': Parameter(_MPC_DEFAULTS.force_bound, '|F| at most'),
    'solver': Parameter(_MPC_DEFAULTS.solver, "'sqp' (CasADi's sqpmethod with qrqp) or "
                        "'ipopt'"),
}

# The adaptive MPC's beside the MPC's: the loop's actuator it plans for, its estimator.
AMPC = {
    'delay_steps': Parameter(0, "the loop's delay in steps (the plant's delay_steps)"),
    'force_limit': Parameter(0.0, "the actuator's force limit (the plant's; 0: none)"),
    'estimator_window': Parameter(MuEstimator.window, 'steps of each regression of the mu '
                                  'estimator'),
    'estimator_forgetting': Parameter(MuEstimator.forgetting, "weight a step keeps of the "
                                      "estimator's past regressions, in (0, 1]"),
    'estimator_prior_weight': Parameter(MuEstimator.prior_weight, 'weight of the model mu '
                                        'before any data'),
}

# A plugin's law that plans with the loop's step (holds_force_over_step).
STEP = {'dt': Parameter(0.01, "the loop's step the law plans with, s")}
