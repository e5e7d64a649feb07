"""A Kalman filter of the measured state for the MPC, so that it plans from an estimate
rather than from each raw noisy sample: an extended one over the plant's own step, with a
force disturbance as a third state (offset-free MPC).

The state is (x, x', d): d is a force the plant feels beside the one sent (a disturbance,
or what a wrong model makes look like one), held over each step like the force.  Each step
the filter predicts the state from the last estimate with the force that acted over the
step plus d (RK4, the force held, at the law's mu: its model or its estimate), linearised
by the complex step through the same code (exact to rounding), and corrects it with
the measurement of x and x', whose noise it takes as `measurement_noise` (a std on
each).  `process_noise` is the std of the model's error on x' a step;
`disturbance_noise` the std of d's change a step.  With `measurement_noise` 0 the
estimate is the measurement, and d is 0, as without a filter.  It costs ~60 us a step,
a tenth of the MPC's solve.
"""

from dataclasses import dataclass, field

from vdp_plant.dynamics import rk4_step
from vdp_plant.validation import check, finite_number

# Plain floats, lists of rows: 3 x 3 matrices in numpy cost ~100 us a step in per-call
# overhead, the MPC's solve 600.
Matrix = list[list[float]]


@dataclass
class StateFilter:
    dt: float
    measurement_noise: float = 0.0  # std of the noise on measured x and x'; 0: no filter
    # The two below from a study of the ten cases under noise 0.05, a wrong model, a delay,
    # a limit and a 20 N step disturbance (docs/robustness.md): smaller lets the model
    # average more samples, larger follows a disturbance sooner.
    process_noise: float = 0.003  # std of the model's error on x' a step
    disturbance_noise: float = 0.1  # std of the disturbance force's change a step, N
    estimate: list | None = field(default=None, init=False)  # [x, x', d]
    covariance: Matrix | None = field(default=None, init=False)

    def __post_init__(self):
        check('dt', self.dt)
        for name in ('measurement_noise', 'process_noise', 'disturbance_noise'):
            finite_number(name, getattr(self, name), nonnegative=True)

    @property
    def active(self) -> bool:
        return self.measurement_noise > 0.0

    @property
    def disturbance(self) -> float:
        """The estimate of d, the force the plant feels beside the one sent."""
        return self.estimate[2] if self.estimate is not None else 0.0  # set only if active

    def update(self, x: float, v: float, force_before: float | None,
               mu: float) -> tuple[float, float]:
        """The estimate of (x, x') after measuring (x, v); `force_before` is the force sent
        that acted over the step to it (None at the first)."""
        if not self.active:
            return x, v
        r = self.measurement_noise ** 2
        if self.estimate is None or force_before is None:
            self.estimate = [x, v, 0.0]
            self.covariance = diagonal(r, r, self.disturbance_noise ** 2)
            return x, v
        predicted, p = self.predict(force_before, mu)
        # K = P H^T (H P H^T + R)^-1: H picks x and x', so P H^T is P's first two columns
        (a, b), (c, d) = ((p[0][0] + r, p[0][1]), (p[1][0], p[1][1] + r))
        det = a * d - b * c
        inverse = ((d / det, -b / det), (-c / det, a / det))
        gain = [[row[0] * inverse[0][j] + row[1] * inverse[1][j] for j in range(2)]
                for row in p]
        innovation = (x - predicted[0], v - predicted[1])
        self.estimate = [predicted[i] + gain[i][0] * innovation[0] + gain[i][1] * innovation[1]
                         for i in range(3)]
        # P = (I - K H) P
        self.covariance = [[p[i][j] - gain[i][0] * p[0][j] - gain[i][1] * p[1][j]
                            for j in range(3)] for i in range(3)]
        return self.estimate[0], self.estimate[1]

    def predict(self, force: float, mu: float) -> tuple[list, Matrix]:
        """The state one step on from the estimate, and its covariance A P A^T + Q."""
        x, v, d = self.estimate
        a = step_jacobian(x, v, force + d, mu, self.dt) + [[0.0, 0.0, 1.0]]
        step = rk4_step(x, v, force + d, mu, self.dt)  # the plant's own step, on floats
        p = product(product(a, self.covariance), transposed(a))
        p[1][1] += self.process_noise ** 2
        p[2][2] += self.disturbance_noise ** 2
        return [*step, d], p


_H = 1e-30  # the complex step: far below rounding, so no difference is taken


def step_jacobian(x: float, v: float, force: float, mu: float, dt: float) -> Matrix:
    """The Jacobian of one RK4 step (the plant's own code) in (x, x', F), 2 rows of 3:
    each column the imaginary part of the step from a point moved by i h along one
    input, over h (complex-step differentiation: the step is polynomial arithmetic)."""
    columns = (rk4_step(x + 1j * _H, v, force, mu, dt), rk4_step(x, v + 1j * _H, force, mu, dt),
               rk4_step(x, v, force + 1j * _H, mu, dt))
    return [[column[row].imag / _H for column in columns] for row in range(2)]


def diagonal(*values: float) -> Matrix:
    return [[value if i == j else 0.0 for j in range(len(values))]
            for i, value in enumerate(values)]


def product(a: Matrix, b: Matrix) -> Matrix:
    """a b, for 3 x 3 matrices."""
    (b0, b1, b2) = b
    return [[r0 * b0[j] + r1 * b1[j] + r2 * b2[j] for j in (0, 1, 2)] for r0, r1, r2 in a]


def transposed(a: Matrix) -> Matrix:
    return [list(column) for column in zip(*a)]
