"""A quick look at one run: its time history and phase portrait in one figure, and one
line of metrics.  Works on any bag the project wrote, an interrupted one included."""

import textwrap
from pathlib import Path

import numpy as np

from vdp_plant.errors import ParameterError
from vdp_plant.timing import timing_line

from ..controllers import label
from .metrics import run_metrics
from .real_time import wall_clock_summary
from .records import RunRecord, read_run, run_info_gap


def recorded_prefix(record: RunRecord) -> int:
    """How many steps, from the start, have their command and desired trajectory: all of
    them for a finished run, fewer for one that ended early."""
    missing = ~(np.isfinite(record.force) & np.isfinite(record.xd))
    return int(np.argmax(missing)) if missing.any() else len(record.t)


def load(bag: str | Path) -> RunRecord:
    try:
        record = read_run(bag)
    except Exception as error:  # noqa: BLE001 - every unreadable bag is refused alike
        raise ParameterError(f'bag: cannot read {bag} ({type(error).__name__}: '
                             f'{str(error).splitlines()[0] if str(error) else "no detail"})'
                             ) from None
    gap = run_info_gap(record.run_info)
    if gap:
        raise ParameterError(f'bag: {bag}: {gap}')
    return record


def summary_line(bag: str | Path, record: RunRecord) -> str:
    """'NAME: C mu=1 L=5, finished: RMS error / L (last 20 s) 0.0027, converged; x' RMS error
    / L 0.0060, force change 0.0317 N a step; 5001 steps, loop 2.10 s wall' (all over the
    last 20 s)."""
    controller = record.run_info.get('controller', {})
    lam = controller.get('parameters', {}).get('lam', float('nan'))
    mu = record.run_info.get('plant', {}).get('parameters', {}).get('mu', float('nan'))
    n = recorded_prefix(record)
    state = record.status.get('state') or 'interrupted'
    try:
        limit = record.run_info.get('plant', {}).get('parameters', {}).get('force_limit', 0.0)
        metrics = run_metrics(record.t[:n], record.x[:n], record.v[:n], record.xd[:n],
                              record.applied[:n], lam, record.vd[:n], limit)
        verdict = f"RMS error / L (last 20 s) {metrics.rms_last20:.4f}, " + \
            ('converged' if metrics.converged else 'not converged') + \
            f'; {quality_line(metrics, limit)}'

    except ParameterError as error:
        verdict = f'no metrics ({error})'
    wall = record.stats('plant').values.get('loop_wall_s')
    timing = f', loop {wall:.2f} s wall' if wall is not None else ''
    if record.timing:  # on the wall clock: as the plant counted it, from the bag
        timing += f'; {timing_line(wall_clock_summary(record))}'
    return (f"{Path(bag).name}: {label(controller.get('controller', '?'))} mu={mu:g} "
            f'L={lam:g}, {state}: {verdict}; {len(record.t)} steps{timing}')


def quality_line(metrics, force_limit: float) -> str:
    """The loop's quality beside the position error: "x' RMS error / L 0.0060, force change
    0.62 N a step" (and the share at the force limit where the loop has one)."""
    line = (f"x' RMS error / L {metrics.vel_rms_last20:.4f}, force change "
            f'{metrics.force_change_last20:.3g} N a step')
    return line + (f', at the limit {metrics.at_limit_last20:.0%} of steps'
                   if force_limit else '')


def show_figure(path: str | Path, record: RunRecord, title: str) -> None:
    """x with x_d, x', the force against t, and the phase portrait with the desired circle."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    lam = record.run_info.get('controller', {}).get('parameters', {}).get('lam', 1.0)
    fig = plt.figure(figsize=(11, 6.5))
    grid = fig.add_gridspec(3, 2, width_ratios=(1.6, 1))
    history = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    history[0].plot(record.t, record.xd, color='black', ls='--', lw=0.8, label='x_d')
    history[0].plot(record.t, record.x, lw=0.8, label='x')
    history[0].legend(fontsize=7, loc='upper right')
    history[1].plot(record.t, record.v, lw=0.8)
    history[2].plot(record.t, record.force, lw=0.8, color='tab:red', label='commanded')
    if not np.array_equal(record.force, record.applied, equal_nan=True):
        history[2].plot(record.t, record.applied, lw=0.8, color='tab:purple', label='applied')
        history[2].legend(fontsize=7, loc='upper right')
    for ax, name in zip(history, ('x', "x'", 'F')):
        ax.set_ylabel(name)
    history[2].set_xlabel('t (s)')
    phase = fig.add_subplot(grid[:, 1])
    s = np.linspace(0, 2 * np.pi, 200)
    phase.plot(lam * np.sin(s), lam * np.cos(s), color='black', ls='--', lw=0.8,
               label='desired')
    phase.plot(record.x, record.v, lw=0.6, label='run')
    phase.set_xlabel('x')
    phase.set_ylabel("x'")
    phase.set_aspect('equal', adjustable='datalim')
    phase.legend(fontsize=7)
    fig.suptitle(textwrap.fill(title, 160), fontsize=9)  # a wall-clock run's line is long
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
