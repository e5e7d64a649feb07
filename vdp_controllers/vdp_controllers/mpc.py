"""Nonlinear model-predictive control of the sampled van der Pol loop, with CasADi.

Each step solves, from the estimated state at t_k, a finite-horizon problem over the
plant's own discretisation: RK4 with the force held over each step (the zero-order
hold of the loop), the controller's model of mu.  It minimises the tracking error of
x and x' against x_d = L sin t over the horizon, a cost on the force's change a step
beyond the feed-forward force's, and an optional force penalty, within force bounds, by
SQP (or IPOPT; single shooting: the forces are the unknowns), warm-started from the last
plan shifted by one step.  The first force is applied.  A failed solve falls back to the
last feasible plan's next force, and is counted.  The state it plans from is the Kalman
filter's estimate (state_filter.py), with the disturbance force it estimates, where the
run tells it the sensor's noise; the measurement as is otherwise.  The same law, told the
loop's delay and force limit and given an estimator of mu, is the adaptive MPC
(ampc_node.py).
"""

import math
import time
from dataclasses import dataclass, field

from vdp_plant.actuator import Actuator
from vdp_plant.dynamics import rk4_step
from vdp_plant.validation import one_of

from .laws import inverse_dynamics_force
from .mu_estimation import MuEstimator
from .state_filter import StateFilter


@dataclass(frozen=True)
class MpcSettings:
    horizon: int = 10  # steps, or blocks of hold_steps steps
    # Move blocking: each planned force is held over this many steps, so the plan looks
    # horizon * hold_steps steps ahead with `horizon` unknowns.  Measured (docs/
    # robustness.md): at L = 1 with |F| <= 1.5 N, 10 steps (0.1 s) chase the phase into
    # the limit cycle and stay there (RMS error 110% of L), 10 blocks of 5 converge
    # (2.5e-5 of L); but they cost ~3x the solve, lose precision on the ideal loop
    # (0.18% of L at mu = 10 against 1e-8) and diverge at mu = 10 with 2 steps of delay.
    hold_steps: int = 1
    # x weighted 1,000 times x': with equal weights the 10-step horizon (0.1 s) barely
    # sees a position error, which then decays over tens of seconds (RMS 3.8% of L over
    # 10-30 s at the benchmark, 0.001% with these).  No force penalty by default: 1e-6 F^2
    # already outweighs the tracking error at mu = 10, where F reaches ~1,250.
    weight_x: float = 1000.0
    weight_v: float = 1.0
    weight_force: float = 0.0
    # Weight of the force's change a step beyond the feed-forward force's along x_d, squared
    # (F_(-1) the force acting before the first planned one, none at the run's first step):
    # the rate cost of a practical MPC, so that it does not answer each noisy sample with a
    # new force, measured from the trajectory's own need (6 N a step at mu = 10), which a
    # cost on the bare change would fight: at 1e-2 that raises the ideal loop's error at
    # mu = 10 from 2e-5 to 4e-3 of L, this form to 9e-5.  1e-2 from a study of the ten
    # cases (docs/robustness.md); 0: the cost without it.
    weight_rate: float = 1e-2
    force_bound: float = 1e4  # |F| <= this (the paper's cases need up to ~1,200)
    tolerance: float = 1e-10  # the solver's tolerance (IPOPT's tol; SQP's tol_pr, tol_du)
    max_iter: int = 100  # the solver's iterations per solve
    # 'sqp': CasADi's sqpmethod with its qrqp QP solver, 0.15 ms a step at horizon 10,
    # with IPOPT for a solve it does not converge (far from the trajectory, with the
    # force at its bound, its search direction can vanish before its tolerances are met);
    # 'ipopt': IPOPT alone, the same solutions at ~2 ms a step, most of it IPOPT's
    # set-up per call.
    solver: str = 'sqp'


@dataclass
class MpcStats:
    solves: int = 0
    ipopt_rescues: int = 0  # solves SQP did not converge and IPOPT did
    fallbacks: int = 0  # failed solves, answered with the last plan's next force
    solve_s: float = 0.0
    max_solve_s: float = 0.0

    def as_dict(self):
        return {'solves': self.solves, 'ipopt_rescues': self.ipopt_rescues,
                'fallbacks': self.fallbacks, 'solve_s': self.solve_s,
                'max_solve_s': self.max_solve_s}


def tracking_cost(forces, x, v, t, lam, mu, dt, settings, sin, cos, before=0.0, known=0.0,
                  disturbance=0.0):
    """The horizon's cost of `forces` from the state (x, v) at t; `before` is the force
    acting before the first of them, whose change is weighted only where `known` is 1;
    the plant feels each force plus `disturbance`."""
    cost = rate_cost(forces, t, lam, mu, dt, settings.weight_rate, sin, cos, before, known) \
        if settings.weight_rate else 0.0
    for j, force in enumerate(forces):
        # the plant's own step, on symbols as on floats
        x, v = rk4_step(x, v, force + disturbance, mu, dt)
        tj = t + (j + 1) * dt
        cost = cost + settings.weight_x * (x - lam * sin(tj)) ** 2 \
            + settings.weight_v * (v - lam * cos(tj)) ** 2 + settings.weight_force * force ** 2
    return cost


def rate_cost(forces, t, lam, mu, dt, weight, sin, cos, before, known):
    """The weighted squares of the forces' changes a step beyond the reference force's."""
    reference = [reference_force(t + (j - 1) * dt, lam, mu, sin, cos)
                 for j in range(len(forces) + 1)]  # from the step before the first on
    cost = 0.0
    for j, force in enumerate(forces):
        change = force - (forces[j - 1] if j else before) - (reference[j + 1] - reference[j])
        cost = cost + (weight if j else known * weight) * change ** 2
    return cost


def reference_force(t, lam, mu, sin, cos):
    """The force that holds the plant on x_d = L sin t at t, in the model (the
    feed-forward): its change a step is what the trajectory asks of any law."""
    return inverse_dynamics_force(lam * sin(t), lam * cos(t), -lam * sin(t), mu)


SOLVERS = ('sqp', 'ipopt')


def solver_options(solver: str, settings: MpcSettings) -> dict:
    """CasADi nlpsol options of `solver`, quiet, never raising on a failure."""
    # show_eval_warnings: a trial step of the line search can make the prediction blow
    # up (NaN); the solver rejects it, and a run's log need not say so each time.
    quiet = {'print_time': False, 'error_on_fail': False, 'show_eval_warnings': False}
    if solver == 'ipopt':
        return {**quiet, 'ipopt.print_level': 0, 'ipopt.sb': 'yes',
                'ipopt.tol': settings.tolerance, 'ipopt.max_iter': settings.max_iter}
    return {**quiet, 'qpsol': 'qrqp', 'print_header': False, 'print_iteration': False,
            'print_status': False, 'max_iter': settings.max_iter,
            'tol_pr': settings.tolerance, 'tol_du': settings.tolerance,
            'qpsol_options': {'print_iter': False, 'print_header': False,
                              'print_info': False, 'error_on_fail': False}}


@dataclass
class MpcLaw:
    """force(t, x, v) by MPC; stateful (the warm start), so one law serves one run.

    With `delay_steps` and `force_limit` it plans for the loop's actuator
    (vdp_plant.actuator): the forces it has sent and that have yet to act are known, so it
    predicts the state at which its new command will act and plans from there, within the
    limit.  With an `estimator` (adaptive MPC) it predicts with the estimate of mu from the
    measured states instead of its fixed model.
    """

    lam: float
    mu: float
    dt: float
    settings: MpcSettings = field(default_factory=MpcSettings)
    stats: MpcStats = field(default_factory=MpcStats)
    delay_steps: int = 0
    force_limit: float = 0.0  # 0: none
    estimator: MuEstimator | None = None
    state_filter: StateFilter | None = None  # None: plans from each measurement as is

    def __post_init__(self):
        import casadi  # lazy: only the MPC needs it
        n, d = self.settings.horizon, self.delay_steps
        # p: x, v, t, mu, the force acting before the new one and whether there is one,
        # the estimated disturbance force, then the d forces sent that act before the new
        # one does
        forces, params = casadi.SX.sym('F', n), casadi.SX.sym('p', 7 + d)
        x, v, mu, disturbance = params[0], params[1], params[3], params[6]
        for j in range(d):
            x, v = rk4_step(x, v, params[7 + j] + disturbance, mu, self.dt)
        held = [forces[j] for j in range(n) for _ in range(self.settings.hold_steps)]
        cost = tracking_cost(held, x, v, params[2] + d * self.dt, self.lam, mu, self.dt,
                             self.settings, casadi.sin, casadi.cos, params[4], params[5],
                             disturbance)
        names = ['sqp', 'ipopt'] if one_of('solver', self.settings.solver, SOLVERS) == 'sqp' \
            else ['ipopt']
        problem = {'x': forces, 'p': params, 'f': cost}
        self.solvers = [casadi.nlpsol(f'mpc_{name}', name.replace('sqp', 'sqpmethod'), problem,
                                      solver_options(name, self.settings)) for name in names]
        self.plan = [0.0] * n
        self.actuator = Actuator(d, self.force_limit)  # the loop's, mirrored
        self.bound = min(self.settings.force_bound, self.force_limit or math.inf)
        self.mu_estimate = self.mu
        self._applied = None  # the force acting over the step to the state now measured
        self._sent = None  # the last command sent

    def solve(self, t, x, v):
        """The optimal forces over the horizon from (x, v) at t, and whether a solver
        succeeded (SQP, else IPOPT)."""
        # the last plan, one step on (with blocks of several steps: the last plan)
        guess = self.plan[1:] + self.plan[-1:] if self.settings.hold_steps == 1 else self.plan
        pending = self.actuator.pending()
        before = pending[-1] if pending else self._sent
        disturbance = self.state_filter.disturbance if self.state_filter else 0.0
        params = [x, v, t, self.mu_estimate, before or 0.0, float(before is not None),
                  disturbance, *pending]
        for rank, solver in enumerate(self.solvers):
            solution = solver(x0=guess, p=params, lbx=-self.bound, ubx=self.bound)
            # The solvers meet the bounds to their tolerance only (500.000005 for 500):
            # clipped, what is sent is what the loop's actuator lets act.
            forces = [min(max(float(f), -self.bound), self.bound)
                      for f in solution['x'].full().ravel()]
            if solver.stats()['success'] and all(math.isfinite(f) for f in forces):
                self.stats.ipopt_rescues += rank
                return forces, True
        return forces, False

    def __call__(self, t, x, v):
        started = time.perf_counter()
        if self.estimator is not None:
            self.mu_estimate = self.estimator.update(x, v, self._applied)
        if self.state_filter is not None:
            x, v = self.state_filter.update(x, v, self._applied, self.mu_estimate)
        forces, ok = self.solve(t, x, v)
        elapsed = time.perf_counter() - started
        stats = self.stats
        stats.solves += 1
        stats.solve_s += elapsed
        stats.max_solve_s = max(stats.max_solve_s, elapsed)
        if ok:
            self.plan = forces
        else:
            stats.fallbacks += 1
            self.plan = self.plan[1:] + self.plan[-1:]
        self._applied = self.actuator.apply(self.plan[0])
        self._sent = self.plan[0]
        return self.plan[0]
