"""Forced van der Pol dynamics and the integrators the plant can use.

x'' - mu (1 - x^2) x' + x = F.  The force is held constant over each step
(zero-order hold), as in a sampled control loop.  Plain Python on purpose: a
step is two floats, and numpy's per-call overhead would dominate.
"""

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Union

if TYPE_CHECKING:
    import numpy as np

Values = Union[float, 'np.ndarray']  # the ODE works on scalars and on numpy arrays alike


class Integrator(Protocol):
    def step(self, x: float, v: float, force: float, dt: float) -> tuple[float, float]: ...

INTEGRATORS = ('rk4', 'dopri5')
STATE_BOUND = 1e6  # the plant's default state_bound: beyond it a run has diverged


def vdp_acceleration(x: Values, v: Values, force: Values, mu: float) -> Values:
    """x'' of the forced van der Pol oscillator."""
    return force + mu * (1.0 - x * x) * v - x


def rk4_step(x: float, v: float, force: float, mu: float, dt: float) -> tuple[float, float]:
    """One classical Runge-Kutta step (Simulink's ode4) with the force held."""
    k1x, k1v = v, vdp_acceleration(x, v, force, mu)
    h = 0.5 * dt
    k2x = v + h * k1v
    k2v = vdp_acceleration(x + h * k1x, k2x, force, mu)
    k3x = v + h * k2v
    k3v = vdp_acceleration(x + h * k2x, k3x, force, mu)
    k4x = v + dt * k3v
    k4v = vdp_acceleration(x + dt * k3x, k4x, force, mu)
    return (x + dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x),
            v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v))


@dataclass
class RK4:
    """Fixed-step RK4: one step per control sample."""

    mu: float

    def step(self, x: float, v: float, force: float, dt: float) -> tuple[float, float]:
        return rk4_step(x, v, force, self.mu, dt)


class Dopri5:
    """Adaptive Dormand-Prince (scipy's dopri5) across each held-force step.

    The solver object is reused and re-initialised at every step: the force
    changes between steps, so no state may carry over (lsoda, reused without
    re-initialising, integrates past the step with the old force).
    """

    def __init__(self, mu, rtol=1e-6, atol=1e-10):
        from scipy.integrate import ode  # lazy: scipy costs ~0.3 s to import
        self.mu = mu
        self._force = 0.0
        self._solver = ode(self._rhs).set_integrator(
            'dopri5', rtol=rtol, atol=atol, nsteps=100000)

    def _rhs(self, t, y):
        return (y[1], vdp_acceleration(y[0], y[1], self._force, self.mu))

    def step(self, x: float, v: float, force: float, dt: float) -> tuple[float, float]:
        self._force = force
        self._solver.set_initial_value((x, v), 0.0)
        y = self._solver.integrate(dt)
        if not self._solver.successful():
            raise ArithmeticError(
                f'dopri5 failed at x={x!r}, v={v!r} (return code '
                f'{self._solver.get_return_code()})')
        return float(y[0]), float(y[1])


def diverged(x: float, v: float, bound: float = STATE_BOUND) -> bool:
    """Whether a state is not finite or has |x| or |dx/dt| beyond `bound`."""
    # Written out rather than max(abs(x), abs(v)) > bound: once a step, ~0.1 us less.
    return not (math.isfinite(x) and math.isfinite(v)) or abs(x) > bound or abs(v) > bound


def make_integrator(name: str, mu: float, rtol: float = 1e-6, atol: float = 1e-10) -> Integrator:
    """The integrator called `name` for the plant's mu."""
    if name == 'rk4':
        return RK4(mu)
    if name == 'dopri5':
        return Dopri5(mu, rtol, atol)
    raise ValueError(f"integrator: must be one of {', '.join(INTEGRATORS)}, got {name!r}")
