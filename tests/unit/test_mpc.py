"""The MPC law against a direct solve of the same problem, its model against the plant's
step, and its fallback when a solve fails."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from vdp_controllers.mpc import SOLVERS, MpcLaw, MpcSettings
from vdp_controllers.state_filter import StateFilter
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.timebase import time_grid


def horizon_cost(forces, x, v, t, lam, mu, dt, wx=1000.0, wv=1.0, wr=1e-2, before=None,
                 disturbance=0.0):
    """The MPC's problem written again from its definition, not from the law's code: 10
    steps of RK4 of x'' = mu (1 - x^2) x' - x + F + d with F held over each step, the
    weighted squared error of x and x' against L sin t and L cos t at each step's end, and
    wr times the square of each force's change from the one before (`before` for the
    first, unweighted if None) less the feed-forward force's change over the same step,
    the feed-forward force along x_d being -mu (1 - x_d^2) x_d' (x_d'' + x_d = 0)."""
    def feedforward(s):
        return -mu * (1 - (lam * math.sin(s)) ** 2) * lam * math.cos(s)
    cost = 0.0
    for j, force in enumerate(forces):
        last = forces[j - 1] if j else before
        if last is not None:
            sj = t + j * dt
            cost += wr * (force - last - feedforward(sj) + feedforward(sj - dt)) ** 2
        x, v = horizon_step(x, v, force + disturbance, mu, dt)
        tj = t + (j + 1) * dt
        cost += wx * (x - lam * math.sin(tj)) ** 2 + wv * (v - lam * math.cos(tj)) ** 2
    return cost


def direct_solve(t, x, v, lam, mu, dt, settings, before=None, disturbance=0.0):
    """The same finite-horizon problem, solved by scipy from the floats alone."""
    assert (settings.horizon, settings.weight_x, settings.weight_v, settings.weight_force,
            settings.weight_rate) == (10, 1000.0, 1.0, 0.0, 1e-2)  # what horizon_cost writes
    cost = lambda forces: horizon_cost(forces, x, v, t, lam, mu, dt,  # noqa: E731
                                       before=before, disturbance=disturbance)
    bounds = [(-settings.force_bound, settings.force_bound)] * settings.horizon
    start = np.zeros(settings.horizon)
    result = minimize(cost, start, method='L-BFGS-B', bounds=bounds,
                      options={'ftol': 1e-15, 'gtol': 1e-12, 'maxiter': 10_000})
    return result.x, result.fun


@pytest.mark.parametrize('solver', SOLVERS)
@pytest.mark.parametrize('t, x, v, mu', [(0.0, 1.0, 0.0, 1.0), (7.3, -2.0, 4.0, 10.0),
                                         (31.0, 4.9, 0.5, 5.0)])
def test_the_law_solves_the_horizon_problem(t, x, v, mu, solver):
    settings = MpcSettings(solver=solver)
    law = MpcLaw(5.0, mu, 0.01, settings)
    forces, ok = law.solve(t, x, v)
    want, best = direct_solve(t, x, v, 5.0, mu, 0.01, settings)
    cost = horizon_cost(forces, x, v, t, 5.0, mu, 0.01)
    assert ok and cost <= best * (1 + 1e-6) + 1e-12  # at least as good as scipy's optimum
    assert forces[0] == pytest.approx(want[0], rel=1e-3, abs=1e-3)


def test_the_closed_loop_tracks_at_high_nonlinearity():
    law = MpcLaw(5.0, 10.0, 0.01)
    traj = simulate(law, time_grid(0.01, 20.0), 10.0)
    t, x = np.array(traj.t), np.array(traj.x)
    last = t >= 10.0
    # The report's criterion is RMS below 5% of L; measured here 9.2e-5 of L, 1.7e-5
    # without the cost on the force's change (weight_rate 0), which trades it for a
    # steady force under noise.
    assert np.sqrt(np.mean((x[last] - 5.0 * np.sin(t[last])) ** 2)) / 5.0 < 2e-4
    assert law.stats.solves == len(t) and law.stats.fallbacks == 0


@pytest.mark.parametrize('t, x, v, mu, before, disturbance', [
    (2.0, 4.0, 1.0, 1.0, -3.0, 20.0), (7.3, -2.0, 4.0, 10.0, 150.0, -5.0)])
def test_the_law_weighs_the_change_from_the_force_before_and_plans_for_the_disturbance(
        t, x, v, mu, before, disturbance):
    """The force sent the step before is known and the Kalman filter estimates a
    disturbance force: the problem is the one written out with both."""
    law = MpcLaw(5.0, mu, 0.01, state_filter=StateFilter(0.01, 0.05))
    law._sent = before
    law.state_filter.estimate = [x, v, disturbance]
    forces, ok = law.solve(t, x, v)
    want, best = direct_solve(t, x, v, 5.0, mu, 0.01, law.settings, before, disturbance)
    cost = horizon_cost(forces, x, v, t, 5.0, mu, 0.01, before=before, disturbance=disturbance)
    assert ok and cost <= best * (1 + 1e-6) + 1e-12
    assert forces[0] == pytest.approx(want[0], rel=1e-3, abs=1e-3)
    # without the weight, the first force is another: the weight is in the problem
    bare = MpcLaw(5.0, mu, 0.01, MpcSettings(weight_rate=0.0),
                  state_filter=StateFilter(0.01, 0.05))
    bare._sent = before
    bare.state_filter.estimate = [x, v, disturbance]
    assert abs(bare.solve(t, x, v)[0][0] - forces[0]) > 1e-3


def test_sqp_and_ipopt_give_the_same_loop():
    loops = [simulate(MpcLaw(5.0, 5.0, 0.01, MpcSettings(solver=solver)),
                      time_grid(0.01, 3.0), 5.0) for solver in SOLVERS]
    assert np.max(np.abs(np.subtract(loops[0].force, loops[1].force))) < 1e-6 * 1e3
    assert np.max(np.abs(np.subtract(loops[0].x, loops[1].x))) < 1e-9


def test_an_unknown_solver_is_refused():
    with pytest.raises(ParameterError, match="solver: must be one of sqp, ipopt, got 'osqp'"):
        MpcLaw(5.0, 1.0, 0.01, MpcSettings(solver='osqp'))


@pytest.mark.parametrize('solver', SOLVERS)
def test_a_failed_solve_falls_back_to_the_last_plan_and_is_counted(solver):
    law = MpcLaw(5.0, 1.0, 0.01)
    first = law(0.0, 1.0, 0.0)
    plan = list(law.plan)
    failing = MpcLaw(5.0, 1.0, 0.01, MpcSettings(max_iter=0, solver=solver))
    failing.plan = plan
    assert failing(0.01, 1.0, 0.0) == plan[1]  # the last plan's next force
    assert failing.stats.fallbacks == 1 and first == plan[0]


def test_a_solve_sqp_does_not_converge_is_rescued_by_ipopt_and_counted():
    """Far from the trajectory with a force bound of 1 N, SQP's step vanishes at the bound
    before its tolerances are met; IPOPT solves the same problem, and the law says so."""
    settings = MpcSettings(force_bound=1.0)
    law = MpcLaw(5.0, 1.0, 0.01, settings)
    forces, ok = law.solve(0.3, -8.0, 0.0)
    assert ok and law.stats.ipopt_rescues == 1
    alone, ok_alone = MpcLaw(5.0, 1.0, 0.01, MpcSettings(force_bound=1.0, solver='ipopt')) \
        .solve(0.3, -8.0, 0.0)
    assert ok_alone and forces == pytest.approx(alone, abs=1e-6)
    want, best = direct_solve(0.3, -8.0, 0.0, 5.0, 1.0, 0.01, settings)
    assert horizon_cost(forces, -8.0, 0.0, 0.3, 5.0, 1.0, 0.01) <= best * (1 + 1e-6) + 1e-9
    # At the bound, within IPOPT's bound relaxation (bound_relax_factor, 1e-8 by default).
    assert all(1.0 - 1e-6 < f <= 1.0 + 2e-8 for f in forces)


def horizon_step(x, v, force, mu, dt):
    """One RK4 step of x'' = mu (1 - x^2) x' - x + F with F held, from its definition."""
    def acceleration(x, v):
        return mu * (1 - x * x) * v - x + force
    k1 = (v, acceleration(x, v))
    k2 = (v + dt / 2 * k1[1], acceleration(x + dt / 2 * k1[0], v + dt / 2 * k1[1]))
    k3 = (v + dt / 2 * k2[1], acceleration(x + dt / 2 * k2[0], v + dt / 2 * k2[1]))
    k4 = (v + dt * k3[1], acceleration(x + dt * k3[0], v + dt * k3[1]))
    return (x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


@pytest.mark.parametrize('t, x, v, mu_estimate, limit', [
    (0.0, 1.0, 0.0, 1.3, 60.0), (7.3, -2.0, 4.0, 8.0, 500.0), (31.0, 4.9, 0.5, 5.0, 30.0)])
def test_the_adaptive_law_plans_from_where_its_command_will_act(t, x, v, mu_estimate, limit):
    """With 2 steps of delay the forces already sent act first: the problem is the ideal
    one from the state they lead to, 2 steps on, within the force limit, at the estimate."""
    law = MpcLaw(5.0, 1.0, 0.01, delay_steps=2, force_limit=limit)
    for sent in (-1e4, 12.5):  # the first is clipped to the limit before it acts
        law.actuator.apply(sent)
    law.mu_estimate = mu_estimate
    forces, ok = law.solve(t, x, v)
    x2, v2 = x, v
    for pending in (-limit, 12.5):
        x2, v2 = horizon_step(x2, v2, pending, mu_estimate, 0.01)
    settings = MpcSettings(force_bound=limit)
    # the last force sent acts just before the new one: the first change is weighted
    want, best = direct_solve(t + 0.02, x2, v2, 5.0, mu_estimate, 0.01, settings, before=12.5)
    cost = horizon_cost(forces, x2, v2, t + 0.02, 5.0, mu_estimate, 0.01, before=12.5)
    assert ok and cost <= best * (1 + 1e-6) + 1e-12
    assert max(map(abs, forces)) <= limit
    assert forces[0] == pytest.approx(want[0], rel=1e-3, abs=1e-3)


def test_the_adaptive_closed_loop_holds_a_wrong_model_a_delay_and_a_limit():
    """mu = 10 modelled as 7, 2 steps of delay, the force limited to 1.5 times the peak
    feed-forward force, noise 0.05: measured x 0.07% and x' 0.66% of L over the last 10 s."""
    from vdp_controllers.laws import peak_feedforward_force
    from vdp_controllers.mu_estimation import MuEstimator
    from vdp_plant.actuator import Actuator
    from vdp_plant.perturbations import SensorNoise
    limit = 1.5 * peak_feedforward_force(10.0, 5.0)
    law = MpcLaw(5.0, 7.0, 0.01, delay_steps=2, force_limit=limit,
                 estimator=MuEstimator(7.0, 0.01), state_filter=StateFilter(0.01, 0.05))
    traj = simulate(law, time_grid(0.01, 20.0), 10.0, noise=SensorNoise(0.05, 1),
                    actuator=Actuator(2, limit))
    x_error, v_error, _ = quality(traj, 5.0, 10.0)
    assert x_error < 0.01 and v_error < 0.05
    assert law.mu_estimate == pytest.approx(10.0, rel=0.02)
    assert max(map(abs, traj.applied)) <= limit


def quality(traj, lam, since):
    """RMS errors of x and x' / L and the mean |change| of the applied force a step, from
    `since` on, written out here from their definitions."""
    t, x, v = (np.array(values) for values in (traj.t, traj.x, traj.v))
    later = t >= since
    applied = np.array(traj.applied)[later[:-1]]
    return (np.sqrt(np.mean((x[later] - lam * np.sin(t[later])) ** 2)) / lam,
            np.sqrt(np.mean((v[later] - lam * np.cos(t[later])) ** 2)) / lam,
            np.mean(np.abs(np.diff(applied))))


@pytest.mark.parametrize('measurement_noise, weight_rate', [(0.05, 1e-2), (0.0, 0.0)])
def test_under_noise_the_filter_and_the_rate_cost_make_the_force_steady(measurement_noise,
                                                                        weight_rate):
    """The adaptive MPC at mu = 1, L = 5 under noise 0.05 (C changes its force by 0.62 N a
    step there).  Measured: with the filter and the rate cost x 0.10%, x' 0.56%, 0.64 N a
    step; with neither, as the law was before, x 0.38%, x' 29%, 304 N."""
    from vdp_controllers.mu_estimation import MuEstimator
    from vdp_plant.perturbations import SensorNoise
    law = MpcLaw(5.0, 1.0, 0.01, MpcSettings(weight_rate=weight_rate),
                 estimator=MuEstimator(1.0, 0.01),
                 state_filter=StateFilter(0.01, measurement_noise))
    traj = simulate(law, time_grid(0.01, 20.0), 1.0, noise=SensorNoise(0.05, 1))
    x_error, v_error, change = quality(traj, 5.0, 10.0)
    if measurement_noise:
        assert x_error < 0.01 and v_error < 0.05 and change < 6.2
    else:
        assert v_error > 0.2 and change > 100.0
