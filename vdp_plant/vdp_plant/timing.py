"""The loop on the wall clock: what the plant measures of each step, without rclpy.

On the wall clock the plant integrates step k (from t_k to t_k+1) at its tick k+1, every
dt / real_time_factor of wall time, holding the newest command that has arrived by then,
whatever its stamp.  For the command answering state j it measures its latency, from the
state's publication to the command's arrival at the plant, both on the plant's steady
clock.  A step whose own command was not there at its tick is late: it held an older one,
whose age in steps it records.

The timing topic carries one message per state, stamped like it: the one stamped t_k+1
tells how step k went (TIMING_FIELDS, in JointState's `position`); the one stamped t_0 is
a placeholder published with state 0 during the handshake.  The plant's summary and the
analysis of a bag both come from `timing_summary`, so they count the same.
"""

import math
from array import array
from collections import deque

import numpy as np

# What a timing message holds of its step, in this order.
TIMING_FIELDS = ('age_steps', 'latency_s', 'late', 'tick_lag_s')
CLOCKS = ('lockstep', 'wall')


class WallClockTiming:
    """The timing of one wall-clock run, fed as it happens; `settled()` gives the steps
    whose messages can go out, in step order."""

    def __init__(self):
        self.held = -1  # the newest command that has arrived (its state's index)
        self._sent = {}  # state index -> when it went out, until its command arrives
        self._latency = {}  # command index -> latency, until its step is reported
        self._pending = deque()  # (step, age, late, tick lag) integrated, not yet reported
        self.age, self.late = array('l'), array('b')
        self.latency, self.tick_lag = array('d'), array('d')

    def published(self, k: int, now: float) -> None:
        """State k went out at `now` (again, in the handshake: its latest copy counts)."""
        if k not in self._latency and k > self.held:
            self._sent[k] = now

    def arrived(self, j: int, now: float) -> bool:
        """The command answering state j arrived at `now`; whether it is the newest one (the
        plant then holds it).  A second copy, or an answer to a state never sent, is not."""
        sent = self._sent.pop(j, None)
        if sent is None:
            return False
        self._latency[j] = now - sent
        if j > self.held:
            self.held = j
            return True
        return False

    def tick(self, k: int, lag: float) -> None:
        """Step k is integrated now, holding command `held`, `lag` s after its schedule."""
        self._pending.append((k, k - self.held, self.held != k, lag))

    def settled(self, final: bool = False) -> list[tuple[int, tuple]]:
        """(state index, TIMING_FIELDS values) of the steps whose timing is known, in order:
        their command has arrived, or never will (a newer one came, or the run is over)."""
        out = []
        while self._pending:
            k, age, late, lag = self._pending[0]
            if k in self._latency:
                latency = self._latency.pop(k)
            elif final or self.held > k:
                latency = math.nan
                self._sent.pop(k, None)
            else:
                break
            self._pending.popleft()
            self.age.append(age)
            self.late.append(late)
            self.latency.append(latency)
            self.tick_lag.append(lag)
            out.append((k + 1, (float(age), latency, float(late), lag)))
        return out

    def summary(self, tick_s: float) -> dict:
        return timing_summary(self.latency, self.late, self.tick_lag, tick_s)


def longest_run(flags) -> int:
    """The longest stretch of consecutive true values."""
    best = current = 0
    for flag in flags:
        current = current + 1 if flag else 0
        best = max(best, current)
    return best


def timing_summary(latency, late, tick_lag, tick_s: float) -> dict:
    """The figures of a wall-clock run from its steps' latencies (NaN: the command never
    arrived), late flags and tick lags, its ticks `tick_s` apart: what the plant reports
    and the analysis tables.  `pace` is the share of the target rate the plant kept: below
    1 where its own ticks fell behind their schedule (the plant could not keep up)."""
    latency = np.asarray(latency, dtype=float)
    arrived = latency[np.isfinite(latency)]
    late = np.asarray(late, dtype=bool)
    tick_lag = np.asarray(tick_lag, dtype=float)

    def percentile(values, q):
        return float(np.percentile(values, q)) if len(values) else math.nan
    return {'timed_steps': int(len(late)),
            'latency_p50_s': percentile(arrived, 50), 'latency_p99_s': percentile(arrived, 99),
            'latency_max_s': float(arrived.max()) if len(arrived) else math.nan,
            'late_steps': int(late.sum()),
            'late_share': float(late.mean()) if len(late) else 0.0,
            'longest_late_run': longest_run(late),
            'unanswered': int(len(latency) - len(arrived)),
            'tick_lag_p99_s': percentile(tick_lag, 99),
            'tick_lag_max_s': float(tick_lag.max()) if len(tick_lag) else math.nan,
            'pace': pace(len(tick_lag), tick_lag[-1] if len(tick_lag) else 0.0, tick_s)}


def pace(ticks: int, last_lag: float, tick_s: float) -> float:
    """The share of the target rate kept over `ticks` ticks, the last `last_lag` s late."""
    scheduled = ticks * tick_s
    return scheduled / (scheduled + max(last_lag, 0.0)) if scheduled else 1.0


def timing_line(summary: dict) -> str:
    """The summary of a wall-clock run in one line, for the plant's log and `vdp run`."""
    def ms(key):
        return f'{summary[key] * 1e3:.3g}'
    return (f"latency p50 {ms('latency_p50_s')} ms, p99 {ms('latency_p99_s')} ms, max "
            f"{ms('latency_max_s')} ms; late {summary['late_share']:.2%} of steps "
            f"({summary['late_steps']}, longest run {summary['longest_late_run']}); the plant "
            f"kept {summary['pace']:.0%} of its rate")
