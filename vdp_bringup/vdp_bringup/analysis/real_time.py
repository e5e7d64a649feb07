"""Runs on the wall clock: their timing from the bag (the plant's /vdp/timing), the timing
table with the tracking error beside lockstep, and a figure per run (docs/real-time.md)."""

import dataclasses

import numpy as np

from vdp_controllers.laws import desired_trajectory
from vdp_plant.timing import timing_summary

from ..axes import PAPER_DT, timing_axes
from ..controllers import label
from ..study import relative_label
from .tables import fmt


def with_desired_filled(record, lam):
    """The record with x_d known at every state.  On the wall clock the plant does not wait,
    so the last states may end the run unanswered; their x_d comes from its definition."""
    missing = np.isnan(record.xd)
    if not missing.any():
        return record
    xd, vd, ad = (np.array(values) for values in (record.xd, record.vd, record.ad))
    for i in np.flatnonzero(missing):
        xd[i], vd[i], ad[i] = desired_trajectory(float(record.t[i]), lam)
    return dataclasses.replace(record, xd=xd, vd=vd, ad=ad)


def held_commands(record) -> np.ndarray:
    """The command each step of a wall-clock run held, from the ages the plant recorded
    (the timing stamped t_k+1 is of step k): fed to the loop computed directly
    (vdp_plant.closed_loop.simulate), they give the bag's trajectory, bit for bit."""
    steps = np.arange(len(record.t) - 1)
    return record.force[steps - record.timing['age_steps'][1:].astype(int)]


def wall_clock_summary(record) -> dict:
    """timing_summary of a wall-clock run's steps from its bag (the timing stamped t_0 is
    the handshake's placeholder), with the states whose command never reached the bag."""
    steps = {name: values[1:] for name, values in record.timing.items()}
    plant = record.plant_info.parameters
    tick_s = plant['dt'] / plant.get('real_time_factor', 1.0)
    return {**timing_summary(steps['latency_s'], steps['late'], steps['tick_lag_s'], tick_s),
            'unanswered_states': int(np.isnan(record.force).sum()), 'tick_s': tick_s}


def with_wall_clock(run, record):
    """The analysed run with its timing and the arrays of its figure, where it ran on the
    wall clock."""
    if not record.timing:
        return run
    run.wall_clock = wall_clock_summary(record)
    run.arrays.update(t=record.t, latency=record.timing['latency_s'],
                      age=record.timing['age_steps'])
    return run


def comparison_key(run):
    """What a wall-clock run shares with its lockstep counterpart."""
    rest = tuple(sorted((k, str(v)) for k, v in run.variant.items() if k not in timing_axes()))
    return run.controller, run.case, rest


def timing_table(runs):
    """One line per wall-clock run: its latencies, late steps, the plant's own lag, and its
    RMS error beside the lockstep run of the same case, controller and loop."""
    lockstep = {comparison_key(r): r for r in runs if not r.wall_clock}
    header = ['case', 'controller', 'setting', 'latency p50 (ms)', 'p99 (ms)', 'max (ms)',
              'late steps', 'longest late run', 'tick lag p99 (ms)', 'rate kept',
              'RMS error / L (wall)', 'RMS error / L (lockstep)']
    lines = []
    timed = sorted((r for r in runs if r.wall_clock),
                   key=lambda r: (r.case.mu, r.case.lam, r.controller,
                                  relative_label(r.case, r.variant)))
    for r in timed:
        w = r.wall_clock
        partner = lockstep.get(comparison_key(r))
        setting = {'dt': r.variant.get('dt', PAPER_DT),
                   **{k: v for k, v in r.variant.items() if k not in ('clock', 'dt')}}
        lines.append([
            f'mu={r.case.mu:g}, L={r.case.lam:g}', label(r.controller),
            relative_label(r.case, setting),
            *(fmt(w[key] * 1e3, 3) for key in ('latency_p50_s', 'latency_p99_s',
                                                'latency_max_s')),
            f"{w['late_share']:.2%}", str(w['longest_late_run']),
            fmt(w['tick_lag_p99_s'] * 1e3, 3), f"{w['pace']:.0%}", wall_error(r),
            wall_error(partner) if partner else '-'])
    return header, lines


def wall_error(run):
    return fmt(run.metrics.rms_last20) if run.status == 'finished' else run.status


def timing_figure(path, run):
    """The latency histogram and, over time, the age of the command each step held."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    latency = run.arrays['latency'][1:]
    arrived = latency[np.isfinite(latency)] * 1e3
    fig, (hist, ages) = plt.subplots(1, 2, figsize=(10, 3.2))
    hist.hist(arrived, bins=np.geomspace(max(arrived.min(), 1e-3), arrived.max() * 1.01, 60)
              if len(arrived) else 10, color='tab:blue')
    hist.set_xscale('log')
    hist.set_yscale('log')
    hist.axvline(run.wall_clock['tick_s'] * 1e3, color='tab:red', ls='--', lw=1,
                 label='one tick')
    hist.set_xlabel('command latency, ms (state published to command arrived)')
    hist.set_ylabel('commands')
    hist.legend(fontsize=7)
    t = run.arrays['t'][1:]
    ages.plot(t, run.arrays['age'][1:], lw=0.6, color='tab:orange')
    ages.set_xlabel('t, s')
    ages.set_ylabel('age of the command held, steps')
    w = run.wall_clock
    fig.suptitle(f"{run.name}: late {w['late_share']:.2%} of steps, p99 latency "
                 f"{w['latency_p99_s'] * 1e3:.3g} ms", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
