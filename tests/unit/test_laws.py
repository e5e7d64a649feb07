import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from vdp_controllers import laws
from vdp_controllers.laws import (
    combined_force,
    cooper2017_gains,
    desired_trajectory,
    feedback_force,
    feedforward_force,
    inverse_dynamics_force,
    make_control_law,
    resolve_gains,
    textbook_lqr_gains,
)


@pytest.mark.parametrize('t', [0.0, 0.7, 2.5, 31.4])
@pytest.mark.parametrize('lam, mu', [(1.0, 1.0), (5.0, 1.0), (5.0, 10.0)])
def test_feedforward_is_the_plant_inverse_along_x_d(t, lam, mu):
    # x_d'' + x_d = 0, so FF reduces to -mu (1 - x_d^2) x_d'.
    want = -mu * (1 - (lam * math.sin(t)) ** 2) * lam * math.cos(t)
    assert feedforward_force(t, lam, mu) == pytest.approx(want, abs=1e-12)


def test_inverse_dynamics_off_the_trajectory_in_numbers():
    """Away from x_d, where x_d'' = -x_d no longer hides a sign: F = a - mu (1 - x^2) v + x
    at x = 2, v = 3, a = -1, mu = 1.5 is -1 - 1.5 (1 - 4) 3 + 2 = 14.5."""
    assert inverse_dynamics_force(2.0, 3.0, -1.0, 1.5) == 14.5
    assert inverse_dynamics_force(-0.5, 0.0, 0.25, 4.0) == -0.25  # v = 0: F = a + x
    assert inverse_dynamics_force(0.0, -2.0, 0.0, 3.0) == 6.0  # x = 0: F = a - mu v


def test_desired_trajectory_is_the_circle_of_radius_lam():
    xd, vd, ad = desired_trajectory(1.2, 3.0)
    assert math.hypot(xd, vd) == pytest.approx(3.0)
    assert ad == pytest.approx(-xd)


def test_feedback_uses_the_papers_sign_convention():
    # F = -Kd (x_d' - x') - Kp (x_d - x), at t = 0 where x_d = 0, x_d' = L.
    assert feedback_force(0.0, 1.0, 2.0, 5.0, kp=-2.0, kd=-0.5) == pytest.approx(
        0.5 * (5.0 - 2.0) + 2.0 * (0.0 - 1.0))


def test_combined_is_feedforward_plus_feedback_bit_for_bit():
    gains = cooper2017_gains()
    rng = np.random.default_rng(7)
    for t, x, v in zip(rng.uniform(0.0, 50.0, 200), rng.normal(0.0, 5.0, 200),
                       rng.normal(0.0, 5.0, 200)):
        t, x, v = float(t), float(x), float(v)
        assert combined_force(t, x, v, 5.0, 1.0, gains.kp, gains.kd) == \
            feedforward_force(t, 5.0, 1.0) + feedback_force(t, x, v, 5.0, gains.kp, gains.kd)


def care_gain(a, b, q, r):
    p = solve_continuous_are(np.array(a), np.array(b), np.array(q), np.array([[r]]))
    return (np.array(b).T @ p / r)[0]


def test_cooper2017_gains_are_the_simulink_lqr():
    gains = cooper2017_gains()
    # The constants are python-control's LQR of the model, to the last bits: LAPACK's
    # Riccati solution differs in its last bits between CPUs (an AMD EPYC gives kp
    # ...07427 and kd ...0957 where the constants, 1 - sqrt(2) for kd, say ...0743 and
    # ...09404: 4e-15 relative), and the constants,
    # not the solver, are what every bag of the paper's gains depends on.
    np.testing.assert_allclose((gains.kp, gains.kd), laws._lqr_row(*laws.COOPER2017_MODEL),
                               rtol=1e-13, atol=0)
    assert (gains.kp, gains.kd) == pytest.approx((-2.6818, -0.4142), abs=1e-4)
    k = care_gain([[1, -1], [1, 0]], [[-1], [0]], np.eye(2), 1.0)
    assert (gains.kp, gains.kd) == pytest.approx(tuple(k), abs=1e-9)


@pytest.mark.parametrize('mu', [1.0, 5.0])
def test_textbook_lqr_stabilizes_the_linearization(mu):
    gains = textbook_lqr_gains(mu)
    k = care_gain([[0, 1], [-1, mu]], [[0], [1]], np.eye(2), 1.0)
    assert (gains.kp, gains.kd) == pytest.approx((-k[0], -k[1]), abs=1e-9)
    feedback = np.array([[0], [1]]) @ np.array([[-gains.kp, -gains.kd]])
    closed = np.array([[0, 1], [-1, mu]]) - feedback
    assert max(np.linalg.eigvals(closed).real) < 0


def test_manual_gains_and_unknown_names():
    gains = resolve_gains('manual', 1.0, kp=3.0, kd=4.0)
    assert (gains.kp, gains.kd) == (3.0, 4.0)
    with pytest.raises(ValueError, match='gains: must be one of'):
        resolve_gains('pid', 1.0)
    with pytest.raises(ValueError, match='controller: must be one of ff, fb, c'):
        make_control_law('mpc', 5.0, 1.0)
