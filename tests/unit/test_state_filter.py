"""The MPC's Kalman filter: one step against the textbook update with a finite-difference
Jacobian, the measurement as is without noise, the true state on an exact model, and in a
noisy loop an estimate closer to the true state than the measurement and a disturbance
force found."""

import numpy as np
import pytest

from vdp_controllers.laws import cooper2017_gains, make_control_law
from vdp_controllers.state_filter import StateFilter
from vdp_plant.closed_loop import simulate
from vdp_plant.dynamics import rk4_step
from vdp_plant.perturbations import SensorNoise
from vdp_plant.perturbations.disturbance import Disturbance
from vdp_plant.timebase import time_grid

DT = 0.01


def textbook_update(estimate, covariance, measured, force, mu, r, q, qd):
    """Predict x_k+1 = f(x_k, F + d), P = A P A^T + Q with A by central differences, then
    K = P H^T (H P H^T + R)^-1, x = x + K (z - H x), P = (I - K H) P."""
    def f(state):
        return np.array([*rk4_step(state[0], state[1], force + state[2], mu, DT), state[2]])
    a = np.empty((3, 3))
    for i in range(3):
        step = np.zeros(3)
        step[i] = 1e-6
        a[:, i] = (f(estimate + step) - f(estimate - step)) / 2e-6
    predicted = f(estimate)
    p = a @ covariance @ a.T + np.diag([0.0, q * q, qd * qd])
    h = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    k = p @ h.T @ np.linalg.inv(h @ p @ h.T + r * r * np.eye(2))
    return predicted + k @ (measured - h @ predicted), (np.eye(3) - k @ h) @ p


def test_one_step_is_the_textbook_extended_kalman_update():
    state_filter = StateFilter(DT, 0.05, 0.003, 0.1)
    state_filter.update(1.2, -0.4, None, 2.0)  # the first measurement starts it
    state_filter.estimate = [1.2, -0.4, 3.0]
    state_filter.covariance = [[2e-3, 1e-4, 0.0], [1e-4, 3e-3, 1e-3], [0.0, 1e-3, 0.5]]
    want, want_p = textbook_update(np.array(state_filter.estimate),
                                   np.array(state_filter.covariance),
                                   np.array([1.25, -0.3]), 7.0, 2.0, 0.05, 0.003, 0.1)
    x, v = state_filter.update(1.25, -0.3, 7.0, 2.0)
    np.testing.assert_allclose(state_filter.estimate, want, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(state_filter.covariance, want_p, rtol=1e-6, atol=1e-12)
    assert (x, v) == tuple(state_filter.estimate[:2])  # what the law plans from


def test_without_measurement_noise_the_estimate_is_the_measurement():
    state_filter = StateFilter(DT)
    assert state_filter.update(0.3, 0.7, None, 1.0) == (0.3, 0.7)
    assert state_filter.update(0.9, -2.0, 5.0, 1.0) == (0.9, -2.0)
    assert state_filter.disturbance == 0.0


def test_on_an_exact_model_without_noise_it_follows_the_true_state():
    """Told a noise it does not get, with the model the plant's: each prediction is the
    plant's step, so the estimate stays on the true state."""
    state_filter = StateFilter(DT, 0.05)
    x, v = 1.0, 0.0
    force = None
    for k in range(300):
        estimate = state_filter.update(x, v, force, 3.0)
        assert estimate == pytest.approx((x, v), abs=1e-9)
        force = 10.0 * np.sin(0.01 * k)
        x, v = rk4_step(x, v, force, 3.0, DT)
    assert abs(state_filter.disturbance) < 1e-9


def filtered_loop(noise, disturbance=None, t_end=20.0):
    """C at mu = 1, L = 5 under sensor noise, with the filter beside it fed what C measured
    and applied; (true states, measured, estimates, the filter) over the run."""
    law = make_control_law('c', 5.0, 1.0, cooper2017_gains())
    state_filter = StateFilter(DT, noise)
    measured, estimates = [], []
    last = [None]

    def observed(t, x, v):
        measured.append((x, v))
        estimates.append(state_filter.update(x, v, last[0], 1.0))
        last[0] = law(t, x, v)
        return last[0]
    traj = simulate(observed, time_grid(DT, t_end), 1.0, noise=SensorNoise(noise, 3),
                    disturbance=disturbance)
    return np.c_[traj.x, traj.v], np.array(measured), np.array(estimates), state_filter


def test_in_a_noisy_loop_the_estimate_is_nearer_the_true_state_than_the_measurement():
    true, measured, estimates, _ = filtered_loop(0.05)
    later = slice(500, None)
    measured_error = np.sqrt(np.mean((measured[later] - true[later]) ** 2, axis=0))
    estimate_error = np.sqrt(np.mean((estimates[later] - true[later]) ** 2, axis=0))
    assert measured_error == pytest.approx([0.05, 0.05], rel=0.05)
    # measured: x 0.0042, x' 0.014 (from 0.05 each)
    assert estimate_error[0] < 0.15 * measured_error[0]
    assert estimate_error[1] < 0.4 * measured_error[1]


def test_it_finds_a_step_disturbance_force():
    _, _, _, state_filter = filtered_loop(0.05, Disturbance('step', 20.0, 5.0))
    assert state_filter.disturbance == pytest.approx(20.0, rel=0.05)


def test_a_negative_noise_is_refused():
    from vdp_plant.errors import ParameterError
    with pytest.raises(ParameterError, match='process_noise'):
        StateFilter(DT, 0.05, -1.0)
