"""The online estimate of mu: recursive least squares on the window-integrated dynamics,
against trajectories whose mu is known."""

import pytest

from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_controllers.mu_estimation import MuEstimator
from vdp_plant.actuator import Actuator
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import SensorNoise
from vdp_plant.timebase import time_grid


def estimate_along(mu, lam, model_mu, noise_std=0.0, t_end=30.0, actuator=None):
    """The estimate after a C loop of `t_end` s (its own model off by model_mu), fed the
    measured states and the forces the actuator applied; and its history."""
    law = make_control_law('c', lam, model_mu, resolve_gains('cooper2017', model_mu))
    noise = SensorNoise(noise_std, 7)
    traj = simulate(law, time_grid(0.01, t_end), mu, noise=noise, actuator=actuator)
    estimator = MuEstimator(model_mu, 0.01)
    seen = SensorNoise(noise_std, 8)  # the estimator's measurements: noisy as the loop's
    history = [estimator.update(*seen.measure(t, x, v), traj.applied[k - 1] if k else None)
               for k, (t, x, v) in enumerate(zip(traj.t, traj.x, traj.v))]
    return history[-1], history


@pytest.mark.parametrize('mu, lam, model_mu, noise, tolerance', [
    (1.0, 5.0, 0.7, 0.0, 1e-3), (10.0, 5.0, 7.0, 0.0, 1e-3), (5.0, 5.0, 6.5, 0.0, 1e-3),
    (1.0, 1.0, 1.3, 0.05, 0.01), (5.0, 5.0, 6.5, 0.05, 0.01), (3.0, 5.0, 2.1, 0.05, 0.01)])
def test_the_estimate_recovers_mu(mu, lam, model_mu, noise, tolerance):
    """Measured: within 0.06% without noise and 0.4% with noise std 0.05 after 30 s."""
    final, _ = estimate_along(mu, lam, model_mu, noise)
    assert final == pytest.approx(mu, rel=tolerance)


def test_the_estimate_starts_at_the_model_and_moves_once_a_window_is_full():
    _, history = estimate_along(5.0, 5.0, 3.5, t_end=2.0)
    assert history[:50] == [3.5] * 50  # the first 50-step window is not full yet
    assert abs(history[60] - 5.0) < abs(3.5 - 5.0) / 10  # then within a tenth in 0.1 s


def test_the_estimate_holds_under_delay_and_a_force_limit():
    final, _ = estimate_along(5.0, 5.0, 6.5, actuator=Actuator(2, 400.0))
    assert final == pytest.approx(5.0, rel=1e-3)


@pytest.mark.parametrize('settings, message', [
    ({'forgetting': 0.0}, r'estimator_forgetting: must be in \(0, 1\], got 0.0'),
    ({'window': 0}, 'estimator_window: must be a whole number >= 1, got 0'),
    ({'prior_weight': 0.0}, 'estimator_prior_weight: must be > 0, got 0.0')])
def test_bad_settings_are_refused(settings, message):
    with pytest.raises(ParameterError, match=message):
        MuEstimator(1.0, 0.01, **settings)
