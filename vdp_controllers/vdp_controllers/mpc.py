"""Nonlinear model-predictive control of the sampled van der Pol loop, with CasADi.

Each step solves, from the measured state at t_k, a finite-horizon problem over the
plant's own discretisation: RK4 with the force held over each step (the zero-order
hold of the loop), the controller's model of mu.  It minimises the tracking error of
x and x' against x_d = L sin t over the horizon, plus a small force penalty, within
force bounds, by IPOPT (single shooting: the forces are the unknowns), warm-started
from the last plan shifted by one step.  The first force is applied.  A failed solve
falls back to the last feasible plan's next force, and is counted.
"""

import math
import time
from dataclasses import dataclass, field

from vdp_plant.dynamics import rk4_step


@dataclass(frozen=True)
class MpcSettings:
    horizon: int = 10  # steps
    # x weighted 1,000 times x': with equal weights the 10-step horizon (0.1 s) barely
    # sees a position error, which then decays over tens of seconds (RMS 3.8% of L over
    # 10-30 s at the benchmark, 0.001% with these).  No force penalty by default: 1e-6 F^2
    # already outweighs the tracking error at mu = 10, where F reaches ~1,250.
    weight_x: float = 1000.0
    weight_v: float = 1.0
    weight_force: float = 0.0
    force_bound: float = 1e4  # |F| <= this (the paper's cases need up to ~1,200)
    tolerance: float = 1e-10  # IPOPT's tol
    max_iter: int = 100  # IPOPT's iterations per solve


@dataclass
class MpcStats:
    solves: int = 0
    fallbacks: int = 0  # failed solves, answered with the last plan's next force
    solve_s: float = 0.0
    max_solve_s: float = 0.0

    def as_dict(self):
        return {'solves': self.solves, 'fallbacks': self.fallbacks, 'solve_s': self.solve_s,
                'max_solve_s': self.max_solve_s}


def tracking_cost(forces, x, v, t, lam, mu, dt, settings, sin, cos):
    """The horizon's cost of `forces` from the state (x, v) at t."""
    cost = 0.0
    for j, force in enumerate(forces):
        x, v = rk4_step(x, v, force, mu, dt)  # the plant's own step, on symbols as on floats
        tj = t + (j + 1) * dt
        cost = cost + settings.weight_x * (x - lam * sin(tj)) ** 2 \
            + settings.weight_v * (v - lam * cos(tj)) ** 2 + settings.weight_force * force ** 2
    return cost


@dataclass
class MpcLaw:
    """force(t, x, v) by MPC; stateful (the warm start), so one law serves one run."""

    lam: float
    mu: float
    dt: float
    settings: MpcSettings = field(default_factory=MpcSettings)
    stats: MpcStats = field(default_factory=MpcStats)

    def __post_init__(self):
        import casadi  # lazy: only the MPC needs it
        n = self.settings.horizon
        forces, params = casadi.SX.sym('F', n), casadi.SX.sym('p', 3)  # p: x, v, t
        cost = tracking_cost([forces[j] for j in range(n)], params[0], params[1], params[2],
                             self.lam, self.mu, self.dt, self.settings, casadi.sin, casadi.cos)
        options = {'ipopt.print_level': 0, 'ipopt.sb': 'yes', 'print_time': False,
                   'error_on_fail': False, 'ipopt.tol': self.settings.tolerance,
                   'ipopt.max_iter': self.settings.max_iter}
        self.solver = casadi.nlpsol('mpc', 'ipopt', {'x': forces, 'p': params, 'f': cost},
                                    options)
        self.plan = [0.0] * n

    def solve(self, t, x, v):
        """The optimal forces over the horizon from (x, v) at t, and whether IPOPT succeeded."""
        bound = self.settings.force_bound
        guess = self.plan[1:] + self.plan[-1:]  # the last plan, one step on
        solution = self.solver(x0=guess, p=[x, v, t], lbx=-bound, ubx=bound)
        return [float(f) for f in solution['x'].full().ravel()], \
            bool(self.solver.stats()['success'])

    def __call__(self, t, x, v):
        started = time.perf_counter()
        forces, ok = self.solve(t, x, v)
        elapsed = time.perf_counter() - started
        stats = self.stats
        stats.solves += 1
        stats.solve_s += elapsed
        stats.max_solve_s = max(stats.max_solve_s, elapsed)
        if ok and all(math.isfinite(f) for f in forces):
            self.plan = forces
        else:
            stats.fallbacks += 1
            self.plan = self.plan[1:] + self.plan[-1:]
        return self.plan[0]
