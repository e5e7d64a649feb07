import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vdp_plant.dynamics import Dopri5, make_integrator, rk4_step, vdp_acceleration


def reference_step(x, v, force, mu, dt):
    """A tight adaptive solution of the same held-force step."""
    sol = solve_ivp(lambda t, y: [y[1], force + mu * (1 - y[0] ** 2) * y[1] - y[0]],
                    (0.0, dt), [x, v], method='DOP853', rtol=1e-13, atol=1e-14)
    return sol.y[0, -1], sol.y[1, -1]


def test_acceleration_is_the_van_der_pol_equation():
    # x'' = F + mu (1 - x^2) x' - x at a hand-checked point: 0.5 + 2 (1 - 4) 3 - 2
    assert vdp_acceleration(2.0, 3.0, 0.5, 2.0) == pytest.approx(-19.5)


@pytest.mark.parametrize('x, v, force, mu', [(1.0, 0.0, 0.0, 1.0), (-2.0, 3.0, 7.5, 5.0),
                                             (0.3, -4.0, -20.0, 10.0)])
def test_rk4_step_has_fifth_order_local_error(x, v, force, mu):
    for dt in (0.01, 0.005):
        got = rk4_step(x, v, force, mu, dt)
        want = reference_step(x, v, force, mu, dt)
        assert math.dist(got, want) < 50 * max(1.0, mu) ** 4 * dt ** 5


def test_rk4_whole_unforced_run_tracks_the_adaptive_solution():
    x, v = 1.0, 0.0
    for _ in range(5000):
        x, v = rk4_step(x, v, 0.0, 1.0, 0.01)
    sol = solve_ivp(lambda t, y: [y[1], (1 - y[0] ** 2) * y[1] - y[0]], (0, 50), [1.0, 0.0],
                    method='DOP853', rtol=1e-12, atol=1e-12)
    assert abs(x - sol.y[0, -1]) < 1e-5 and abs(v - sol.y[1, -1]) < 1e-5


def test_dopri5_step_matches_reference_within_its_tolerance():
    stepper = Dopri5(mu=3.0, rtol=1e-10, atol=1e-12)
    x, v = 1.0, 0.0
    for k in range(200):
        force = math.sin(0.01 * k)
        got = stepper.step(x, v, force, 0.01)
        want = reference_step(x, v, force, 3.0, 0.01)
        assert np.allclose(got, want, rtol=1e-8, atol=1e-10)
        x, v = got


def test_unknown_integrator_names_the_choices():
    with pytest.raises(ValueError, match="integrator: must be one of rk4, dopri5, got 'euler'"):
        make_integrator('euler', 1.0)
