"""A Kalman filter of the measured state for the MPC, so that it plans from an estimate
rather than from each raw noisy sample: an extended one over the plant's own step, with a
force disturbance as a third state (offset-free MPC).

The state is (x, x', d): d is a force the plant feels beside the one sent (a disturbance,
or what a wrong model makes look like one), held over each step like the force.  Each step
the filter predicts the state from the last estimate with the force that acted over the
step plus d (RK4, the force held, at the law's mu: its model or its estimate), linearised
by CasADi's Jacobian of the same step, and corrects it with the measurement of x and x',
whose noise it takes as `measurement_noise` (a std on each).  `process_noise` is the std
of the model's error on x' a step; `disturbance_noise` the std of d's change a step.  With
`measurement_noise` 0 the estimate is the measurement, and d is 0, as without a filter.
"""

from dataclasses import dataclass, field

import numpy as np

from vdp_plant.dynamics import rk4_step
from vdp_plant.validation import check, finite_number

_MEASURED = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # H: x and x' are measured


@dataclass
class StateFilter:
    dt: float
    measurement_noise: float = 0.0  # std of the noise on measured x and x'; 0: no filter
    # The two below from a study of the ten cases under noise 0.05, a wrong model, a delay,
    # a limit and a 20 N step disturbance (docs/robustness.md): smaller lets the model
    # average more samples, larger follows a disturbance sooner.
    process_noise: float = 0.003  # std of the model's error on x' a step
    disturbance_noise: float = 0.1  # std of the disturbance force's change a step, N
    estimate: np.ndarray | None = field(default=None, init=False)  # (x, x', d)
    covariance: np.ndarray | None = field(default=None, init=False)

    def __post_init__(self):
        check('dt', self.dt)
        for name in ('measurement_noise', 'process_noise', 'disturbance_noise'):
            finite_number(name, getattr(self, name), nonnegative=True)
        self._process = np.diag([0.0, self.process_noise ** 2, self.disturbance_noise ** 2])
        self._measurement = np.eye(2) * self.measurement_noise ** 2
        self._jacobian = None  # CasADi's, built at the first prediction

    @property
    def active(self) -> bool:
        return self.measurement_noise > 0.0

    @property
    def disturbance(self) -> float:
        """The estimate of d, the force the plant feels beside the one sent."""
        return float(self.estimate[2]) if self.active and self.estimate is not None else 0.0

    def update(self, x: float, v: float, force_before: float | None,
               mu: float) -> tuple[float, float]:
        """The estimate of (x, x') after measuring (x, v); `force_before` is the force sent
        that acted over the step to it (None at the first)."""
        if not self.active:
            return x, v
        if self.estimate is None or force_before is None:
            r = self.measurement_noise ** 2
            self.estimate = np.array([x, v, 0.0])
            self.covariance = np.diag([r, r, self.disturbance_noise ** 2])
            return x, v
        predicted, covariance = self.predict(force_before, mu)
        innovation = np.array([x, v]) - predicted[:2]
        gain = covariance @ _MEASURED.T @ np.linalg.inv(
            covariance[:2, :2] + self._measurement)
        self.estimate = predicted + gain @ innovation
        self.covariance = (np.eye(3) - gain @ _MEASURED) @ covariance
        return float(self.estimate[0]), float(self.estimate[1])

    def predict(self, force: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
        """The state one step on from the estimate, and its covariance A P A^T + Q."""
        if self._jacobian is None:
            self._jacobian = step_jacobian(self.dt)
        x, v, d = (float(value) for value in self.estimate)
        step = rk4_step(x, v, force + d, mu, self.dt)  # the plant's own step, on floats
        a = np.eye(3)
        a[:2, :] = self._jacobian([x, v], force + d, mu).full()
        return np.array([*step, d]), a @ self.covariance @ a.T + self._process


def step_jacobian(dt: float):
    """CasADi's Jacobian of one RK4 step in (x, x', d), d added to the held force, as a
    function of ((x, x'), F + d, mu): the same code as the plant's step, differentiated."""
    import casadi  # lazy: only the MPC needs it
    state, force, mu = casadi.SX.sym('s', 2), casadi.SX.sym('F'), casadi.SX.sym('mu')
    step = casadi.vertcat(*rk4_step(state[0], state[1], force, mu, dt))
    return casadi.Function('step_jacobian', [state, force, mu],
                           [casadi.horzcat(casadi.jacobian(step, state),
                                           casadi.jacobian(step, force))])
