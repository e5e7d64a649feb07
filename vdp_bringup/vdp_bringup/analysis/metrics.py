"""Tracking metrics of a recorded run, as plain numpy functions.

The paper's metric (eq. relerr) is the mean of |(x - x_d) / x_d| over the
samples.  It is undefined where x_d = 0 and dominated by the samples next to
those zeros, so the robust metrics below stand beside it.
"""

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from vdp_plant.errors import ParameterError
from vdp_plant.validation import finite_number

# Samples with |x_d| below this fraction of L are left out of the relative error: on a
# grid through t = 0 that is t = 0 alone (x_d = L sin 0 = 0 exactly).
ZERO_FRACTION = 1e-12
CONVERGED_RMS = 0.05  # RMS error over the last 20 s below 5% of L counts as converged
# The robustness study's verdict "holds" (docs/robustness.md#holds-the-verdict-beyond-position):
# converged, x' tracked to the same 5% of L (x_d' = L cos t has x_d's amplitude), and a
# force that changes a step at most HOLDS_FORCE_CHANGE times as much as the reference
# controller's in the same case and loop (C: feedback on the same measured states).
HOLDS_VELOCITY_RMS = 0.05
HOLDS_FORCE_CHANGE = 10.0
HOLDS_REFERENCE = 'c'


def relative_error(x: ArrayLike, xd: ArrayLike, lam: float) -> float:
    """The paper's average absolute relative error; samples with x_d = 0 are left out."""
    x, xd = np.asarray(x, float), np.asarray(xd, float)
    keep = np.abs(xd) > ZERO_FRACTION * lam
    if not keep.any():
        return float('nan')
    return float(np.mean(np.abs((x[keep] - xd[keep]) / xd[keep])))


def _window(t, seconds):
    t = np.asarray(t, float)
    return t >= t[-1] - seconds


def rms_error(t: ArrayLike, x: ArrayLike, xd: ArrayLike, lam: float, last: float = 20.0) -> float:
    """RMS of x - x_d over the last `last` seconds, divided by L."""
    w = _window(t, last)
    return float(np.sqrt(np.mean((np.asarray(x)[w] - np.asarray(xd)[w]) ** 2)) / lam)


def radius_error(t: ArrayLike, x: ArrayLike, v: ArrayLike, lam: float,
                 last: float = 20.0) -> float:
    """Mean |sqrt(x^2 + x'^2) - L| / L over the last `last` seconds: the distance from
    the desired circle in the phase plane, whatever the phase."""
    w = _window(t, last)
    radius = np.hypot(np.asarray(x)[w], np.asarray(v)[w])
    return float(np.mean(np.abs(radius - lam)) / lam)


def convergence_time(t: ArrayLike, x: ArrayLike, xd: ArrayLike, lam: float,
                     band: float = 0.01) -> float:
    """First time after which |x - x_d| stays within band * L to the end; NaN if never."""
    outside = np.abs(np.asarray(x) - np.asarray(xd)) > band * lam
    if not outside.any():
        return float(np.asarray(t)[0])
    last_out = np.flatnonzero(outside)[-1]
    return float(np.asarray(t)[last_out + 1]) if last_out + 1 < len(t) else float('nan')


def velocity_error(t: ArrayLike, v: ArrayLike, vd: ArrayLike, lam: float,
                   last: float = 20.0) -> float:
    """RMS of x' - x_d' over the last `last` seconds, divided by L: whether the velocity
    is tracked too (a controller that holds x by a chattering force may miss it widely)."""
    return rms_error(t, v, vd, lam, last)


def force_change(t: ArrayLike, force: ArrayLike, last: float = 20.0) -> float:
    """Mean |F_(k+1) - F_k| over the steps of the last `last` seconds, in N a step: the
    chattering of the force the actuator applied (`force[k]`, over the step from state k;
    the last state has no step after it)."""
    held = np.asarray(force, float)[:-1]
    w = _window(t, last)[:-1]
    return float(np.mean(np.abs(np.diff(held[w])))) if w.sum() > 1 else float('nan')


def limit_share(t: ArrayLike, force: ArrayLike, force_limit: float,
                last: float = 20.0) -> float:
    """The share of the steps of the last `last` seconds whose applied force is at the
    actuator's limit (|F| = force_limit; 0 for a loop without one)."""
    if not force_limit:
        return 0.0
    held = np.abs(np.asarray(force, float)[:-1])
    w = _window(t, last)[:-1]
    return float(np.mean(held[w] >= force_limit)) if w.any() else float('nan')


def control_effort(t: ArrayLike, force: ArrayLike) -> float:
    """Integral of F^2 over the run with the force held over each step (zero-order hold)."""
    t, force = np.asarray(t, float), np.asarray(force, float)
    return float(np.sum(force[:-1] ** 2 * np.diff(t)))


@dataclass(frozen=True)
class RunMetrics(Mapping):
    """Every metric of one run; read by attribute, or by name as a mapping
    (`metrics['rms_last20']`, the tables' columns and the index's)."""

    relerr: float  # the paper's relative error (eq. 20)
    rms_last20: float  # RMS error of x over the last 20 s, / L
    radius_err_last20: float  # of the phase-plane radius, / L
    converge_time_1pct: float  # s, the error first within 1% of L for good
    effort: float  # integral of F^2 over the run
    converged: bool  # the paper's criterion: rms_last20 below CONVERGED_RMS
    # The loop's quality beside the paper's position error (docs/sweeps-and-analysis.md):
    vel_rms_last20: float = float('nan')  # RMS error of x' over the last 20 s, / L
    force_change_last20: float = float('nan')  # mean |change of the applied F| a step, N
    at_limit_last20: float = 0.0  # share of the last 20 s's steps at the force limit

    def __getitem__(self, name):
        if name not in self._names():
            raise KeyError(name)
        return getattr(self, name)

    def __iter__(self):
        return iter(self._names())

    def __len__(self):
        return len(self._names())

    @classmethod
    def _names(cls):
        return [f.name for f in fields(cls)]

    def to_dict(self) -> dict:
        return dict(self)

    @classmethod
    def from_dict(cls, values: Mapping) -> 'RunMetrics':
        """From a mapping with every metric; ParameterError naming the first one it lacks."""
        lacking = next((name for name in cls._names() if name not in values), None)
        if lacking:
            raise ParameterError(f'metrics: lack {lacking!r}')
        return cls(**{name: values[name] for name in cls._names()})


# A run that diverged (the plant ended it past its state bound) has no error to measure:
# it did not converge, and a study counts it so rather than leaving it out.
DIVERGED_METRICS = RunMetrics(relerr=float('nan'), rms_last20=float('inf'),
                              radius_err_last20=float('inf'), converge_time_1pct=float('nan'),
                              effort=float('nan'), converged=False,
                              vel_rms_last20=float('inf'))


def converged(rms: float) -> bool:
    return bool(np.isfinite(rms) and rms < CONVERGED_RMS)


def holds(metrics: RunMetrics, reference: RunMetrics | None) -> bool | None:
    """The verdict a control engineer would sign: converged (the paper's criterion), x'
    tracked within HOLDS_VELOCITY_RMS, and the force's change a step within
    HOLDS_FORCE_CHANGE times the reference controller's in the same case and loop; None
    where only that comparison is left and there is no reference to compare with."""
    if not metrics.converged or not metrics.vel_rms_last20 < HOLDS_VELOCITY_RMS:
        return False
    if reference is None or not np.isfinite(reference.force_change_last20):
        return None
    return bool(metrics.force_change_last20 <=
                HOLDS_FORCE_CHANGE * reference.force_change_last20)


def _checked(name, values, length):
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or len(values) != length:
        raise ParameterError(f'{name}: must be {length} samples, got shape {values.shape}')
    if not np.isfinite(values).all():
        raise ParameterError(f'{name}: must hold finite numbers only')
    return values


def run_metrics(t: ArrayLike, x: ArrayLike, v: ArrayLike, xd: ArrayLike, force: ArrayLike,
                lam: float, vd: ArrayLike | None = None,
                force_limit: float = 0.0) -> RunMetrics:
    """Every metric of one trajectory, by name; ParameterError for inputs that are not
    one finite trajectory of at least two increasing samples.  `force` is the force
    applied over the step from each state; without `vd` (the desired velocity) the
    velocity error is not measured (NaN)."""
    lam = finite_number('lam', lam, positive=True)
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.isfinite(t).all() or not (np.diff(t) > 0).all():
        raise ParameterError('t: must be at least two finite, increasing times')
    x, v, xd, force = (_checked(name, values, len(t)) for name, values in
                       (('x', x), ('v', v), ('xd', xd), ('force', force)))
    with np.errstate(over='ignore', invalid='ignore'):
        rms = rms_error(t, x, xd, lam)
        metrics = RunMetrics(relerr=relative_error(x, xd, lam), rms_last20=rms,
                             radius_err_last20=radius_error(t, x, v, lam),
                             converge_time_1pct=convergence_time(t, x, xd, lam),
                             effort=control_effort(t, force), converged=converged(rms),
                             vel_rms_last20=velocity_error(
                                 t, v, _checked('vd', vd, len(t)), lam)
                             if vd is not None else float('nan'),
                             force_change_last20=force_change(t, force),
                             at_limit_last20=limit_share(t, force, force_limit))
    for name in ('rms_last20', 'radius_err_last20', 'effort', 'vel_rms_last20',
                 'force_change_last20'):
        if np.isinf(metrics[name]) or name in ('rms_last20', 'radius_err_last20', 'effort') \
                and not np.isfinite(metrics[name]):
            raise ParameterError(f'{name}: overflows for samples this large '
                                 f'(|x| up to {np.max(np.abs(x)):.3g})')
    return metrics
