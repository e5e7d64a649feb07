"""Simulated time of the lockstep loop.

Step k happens at k * dt_ns nanoseconds.  Integers are the source of truth so
that message stamps are exact, and every component turns a stamp into seconds
with the same `seconds()`, so the ROS loop and a direct simulation compute
bit-identical times.
"""

from dataclasses import dataclass

from .errors import ParameterError
from .validation import finite_number

NS_PER_S = 10**9
MAX_T_END_S = 2**31 - 1  # a stamp's seconds are an int32 (builtin_interfaces/Time)


def seconds(ns: int) -> float:
    """Nanoseconds to seconds, the one conversion used everywhere."""
    return ns / 1e9


@dataclass(frozen=True)
class TimeGrid:
    """The sample times 0, dt, ..., n_steps * dt of a run."""

    dt_ns: int
    n_steps: int

    @property
    def dt(self) -> float:
        return seconds(self.dt_ns)

    @property
    def t_end(self) -> float:
        return seconds(self.dt_ns * self.n_steps)

    def stamp_ns(self, k: int) -> int:
        return k * self.dt_ns

    def t(self, k: int) -> float:
        return seconds(k * self.dt_ns)

    def times(self) -> list[float]:
        """Every sample time t_0 .. t_N, as the loop computes them."""
        return [self.t(k) for k in range(self.n_steps + 1)]


def time_grid(dt: float, t_end: float) -> TimeGrid:
    """The grid for step `dt` up to `t_end` (seconds); dt must divide t_end."""
    dt = finite_number('dt', dt, positive=True)
    t_end = finite_number('t_end', t_end, positive=True)
    if t_end > MAX_T_END_S:
        raise ParameterError(f"t_end: must be at most {MAX_T_END_S} s (a stamp's seconds are "
                             f'an int32), got {t_end!r}')
    not_a_divisor = ParameterError(
        f'dt: must divide t_end into a whole number of steps, got dt={dt!r}, t_end={t_end!r}')
    if dt > t_end:
        raise not_a_divisor
    dt_ns = round(dt * NS_PER_S)
    if dt_ns < 1 or abs(dt_ns - dt * NS_PER_S) > 1e-6 * dt * NS_PER_S:
        raise ParameterError(f'dt: must be a whole number of nanoseconds >= 1 ns, got {dt!r}')
    n_steps = round(t_end / dt)
    if n_steps < 1 or abs(n_steps * dt - t_end) > 1e-9 * max(t_end, 1.0):
        raise not_a_divisor
    return TimeGrid(dt_ns, n_steps)
