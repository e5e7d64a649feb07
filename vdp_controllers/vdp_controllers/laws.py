"""Control laws of the paper (section 3.2) as pure functions.

Desired trajectory x_d = L sin t.  Sign convention of the paper's eq. 15:
F_FB = -Kd (x_d' - x') - Kp (x_d - x), so the Simulink model's LQR gains
(Kp, Kd) = (-2.6818, -0.4142) give F = 2.6818 (x_d - x) + 0.4142 (x_d' - x').
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

GAIN_SETS = ('cooper2017', 'lqr', 'manual')
LAWS = ('ff', 'fb', 'c')


def desired_trajectory(t: float, lam: float) -> tuple[float, float, float]:
    """(x_d, x_d', x_d'') of the desired circle of radius `lam` at time t."""
    s, c = math.sin(t), math.cos(t)
    return lam * s, lam * c, -lam * s


def inverse_dynamics_force(xr: float, vr: float, ar: float, mu: float) -> float:
    """The force under which the plant follows the reference (xr, vr, ar) exactly."""
    return ar - mu * (1.0 - xr * xr) * vr + xr


def peak_feedforward_force(mu: float, lam: float) -> float:
    """The largest |F| the nominal feed-forward needs over a period of x_d = L sin t (from
    x_d alone): the scale of a force limit that the trajectory itself cannot do without."""
    import numpy as np  # lazy: the laws themselves are plain floats
    phase = np.linspace(0.0, 2.0 * math.pi, 2001)
    xd, vd = lam * np.sin(phase), lam * np.cos(phase)
    return float(np.max(np.abs(inverse_dynamics_force(xd, vd, -xd, mu))))


def pd_force(xr: float, vr: float, x: float, v: float, kp: float, kd: float) -> float:
    """Linearized PD feedback toward the reference, in the paper's sign convention."""
    return -kd * (vr - v) - kp * (xr - x)


def feedforward_force(t: float, lam: float, mu: float) -> float:
    """Idealized nonlinear feed-forward: the plant's own dynamics along x_d."""
    xd, vd, ad = desired_trajectory(t, lam)
    return inverse_dynamics_force(xd, vd, ad, mu)


def feedback_force(t: float, x: float, v: float, lam: float, kp: float, kd: float) -> float:
    """Linearized PD feedback toward x_d."""
    xd, vd, _ = desired_trajectory(t, lam)
    return pd_force(xd, vd, x, v, kp, kd)


def combined_force(t: float, x: float, v: float, lam: float, mu: float, kp: float,
                   kd: float) -> float:
    """C = FF + FB, bit for bit their sum, with x_d computed once."""
    xd, vd, ad = desired_trajectory(t, lam)
    return inverse_dynamics_force(xd, vd, ad, mu) + pd_force(xd, vd, x, v, kp, kd)


@dataclass(frozen=True)
class Gains:
    kp: float
    kd: float


def _lqr_row(a, b, q, r):
    import control  # lazy: python-control pulls in scipy
    k, _, _ = control.lqr(a, b, q, r)
    return float(k[0, 0]), float(k[0, 1])


# control.lqr of the Simulink model's A=[[1,-1],[1,0]], B=[[-1],[0]], Q=I, R=1, to the last
# bit (tests/unit/test_laws.py computes them again): constants, so that no controller pays
# for importing python-control (1.4 s) unless it asks for 'lqr' gains.
COOPER2017_MODEL = ([[1.0, -1.0], [1.0, 0.0]], [[-1.0], [0.0]], [[1.0, 0.0], [0.0, 1.0]], 1.0)
COOPER2017_KP_KD = (-2.68179283050743, -0.41421356237309404)


def cooper2017_gains() -> 'Gains':
    """The Simulink model's gains: LQR of A=[[1,-1],[1,0]], B=[[-1],[0]], Q=I, R=1.

    The model takes Kp, Kd as the first and second entries of K unchanged.
    """
    return Gains(*COOPER2017_KP_KD)


def textbook_lqr_gains(mu: float, q: Sequence[float] = (1.0, 1.0), r: float = 1.0) -> 'Gains':
    """LQR on the linearization about the origin, state [x, x'], at the plant's mu.

    u = -K [e, e'] with e = x - x_d, i.e. F = K1 (x_d - x) + K2 (x_d' - x'):
    in eq. 15's convention Kp = -K1, Kd = -K2.
    """
    k1, k2 = _lqr_row([[0.0, 1.0], [-1.0, mu]], [[0.0], [1.0]],
                      [[q[0], 0.0], [0.0, q[1]]], r)
    return Gains(-k1, -k2)


def resolve_gains(gains: str, mu: float, kp: float = 0.0, kd: float = 0.0,
                  q: Sequence[float] = (1.0, 1.0), r: float = 1.0) -> 'Gains':
    """The (Kp, Kd) that the gain set called `gains` means."""
    if gains == 'cooper2017':
        return cooper2017_gains()
    if gains == 'lqr':
        return textbook_lqr_gains(mu, q, r)
    if gains == 'manual':
        return Gains(float(kp), float(kd))
    raise ValueError(f"gains: must be one of {', '.join(GAIN_SETS)}, got {gains!r}")


def make_control_law(law: str, lam: float, mu: float,
                     gains: 'Gains | None' = None) -> Callable[[float, float, float], float]:
    """force(t, x, v) for the law called 'ff', 'fb' or 'c'."""
    if law == 'ff':
        return lambda t, x, v: feedforward_force(t, lam, mu)
    if law == 'fb':
        return lambda t, x, v: feedback_force(t, x, v, lam, gains.kp, gains.kd)
    if law == 'c':
        return lambda t, x, v: combined_force(t, x, v, lam, mu, gains.kp, gains.kd)
    raise ValueError(f"controller: must be one of {', '.join(LAWS)}, got {law!r}")
