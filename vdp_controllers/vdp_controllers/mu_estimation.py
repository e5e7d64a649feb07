"""Online estimation of the plant's mu from measured states: recursive least squares on
the dynamics integrated over a sliding window.

x'' = F + mu (1 - x^2) x' - x is linear in mu.  Integrated over the last `window` steps,
v_k - v_{k-W} - sum(F dt) + int(x dt) = mu int((1 - x^2) x' dt), with the held forces
summed exactly and the integrals by the trapezoidal rule.  The integral form divides the
sensor noise on x' by the window's length, not by one step as a finite difference would.
Each step adds one regression (y, phi) to a scalar least-squares fit that forgets old
ones by `forgetting` a step and starts from the model's mu with weight `prior_weight`.
"""

from collections import deque
from dataclasses import dataclass, field

from vdp_plant.errors import ParameterError
from vdp_plant.validation import check, finite_number, whole_number


@dataclass
class MuEstimator:
    mu0: float  # the controller's model of mu before any data
    dt: float
    window: int = 50  # steps of each regression
    forgetting: float = 0.9995  # per step: data 20 s old at dt = 0.01 weighs 1/e
    prior_weight: float = 1e-3  # of mu0, in units of phi^2
    estimate: float = field(init=False)
    _states: deque = field(init=False, repr=False)
    _forces: deque = field(init=False, repr=False)

    def __post_init__(self):
        check('model_mu', self.mu0)
        check('dt', self.dt)
        whole_number('estimator_window', self.window, minimum=1)
        if not 0.0 < finite_number('estimator_forgetting', self.forgetting) <= 1.0:
            raise ParameterError('estimator_forgetting: must be in (0, 1], got '
                                 f'{self.forgetting!r}')
        self._sum_phi2 = finite_number('estimator_prior_weight', self.prior_weight,
                                       positive=True)
        self._sum_phi_y = self.prior_weight * self.mu0
        self.estimate = self.mu0
        self._states = deque(maxlen=self.window + 1)
        self._forces = deque(maxlen=self.window)

    def update(self, x: float, v: float, force_before: float | None) -> float:
        """The estimate after the state (x, v) at t_k; `force_before` is the force that acted
        over [t_{k-1}, t_k) (None at t_0)."""
        if force_before is not None:
            self._forces.append(force_before)
        self._states.append((x, v))
        if len(self._states) > self.window:
            y, phi = self.regression()
            a = self.forgetting
            self._sum_phi2 = a * self._sum_phi2 + phi * phi
            self._sum_phi_y = a * self._sum_phi_y + phi * y
            self.estimate = max(0.0, self._sum_phi_y / self._sum_phi2)
        return self.estimate

    def regression(self) -> tuple[float, float]:
        """(y, phi) of the window: y = mu phi for the true mu, up to noise and O(dt^2)."""
        states, dt = list(self._states), self.dt
        position = sum(0.5 * (a[0] + b[0]) for a, b in zip(states, states[1:]))
        damping = sum(0.5 * ((1.0 - a[0] * a[0]) * a[1] + (1.0 - b[0] * b[0]) * b[1])
                      for a, b in zip(states, states[1:]))
        y = states[-1][1] - states[0][1] - dt * (sum(self._forces) - position)
        return y, dt * damping
