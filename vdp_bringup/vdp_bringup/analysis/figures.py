"""The report's figures: phase portraits (the paper's Figures 4-7), time histories
(Figure 8) and the robustness figure, drawn with matplotlib's Agg backend."""

import numpy as np

from vdp_plant.closed_loop import simulate
from vdp_plant.dynamics import vdp_acceleration
from vdp_plant.timebase import time_grid

from ..axes import robustness_axes, run_axes, sized_axes
from ..controllers import label
from .metrics import CONVERGED_RMS
from .tables import controllers_in, robustness_runs

_CYCLES = {}


def inherent_cycle(mu):
    """The unforced van der Pol trajectory from (1, 0) over [0, 50], for the figures."""
    if mu not in _CYCLES:
        traj = simulate(lambda t, x, v: 0.0, time_grid(0.01, 50.0), mu)
        x, v = np.array(traj.x), np.array(traj.v)
        _CYCLES[mu] = (x, v, vdp_acceleration(x, v, 0.0, mu))
    return _CYCLES[mu]


def portrait_figure(path, runs, controllers, cases, second_order):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    by_key = {(r.controller, r.case): r for r in runs}
    fig, axes = plt.subplots(len(controllers), len(cases), squeeze=False,
                             figsize=(2.6 * len(cases) + 0.5, 2.5 * len(controllers)))
    for i, c in enumerate(controllers):
        for j, case in enumerate(cases):
            ax = axes[i][j]
            ax.set_title(f'{label(c)}  mu={case.mu:g}, L={case.lam:g}', fontsize=8)
            ax.tick_params(labelsize=6)
            cx, cv, ca = inherent_cycle(case.mu)
            ax.plot(cx, ca if second_order else cv, color='black', lw=0.7)
            s = np.linspace(0, 2 * np.pi, 200)
            ax.plot(case.lam * np.sin(s), -case.lam * np.sin(s) if second_order
                    else case.lam * np.cos(s), color='tab:gray', ls='--', lw=0.8)
            run = by_key.get((c, case))
            if run is None:
                ax.text(0.5, 0.5, 'no run', transform=ax.transAxes, ha='center')
                continue
            a = run.arrays
            ax.scatter(a['x'], a['a'] if second_order else a['v'], c=a['t'], s=0.3,
                       cmap='viridis')
            extent = 2.5 * max(case.lam, 2.2)
            ax.set_xlim(-extent, extent)
            ax.set_ylim(-extent * (3 if second_order else 1), extent * (3 if second_order else 1))
    fig.supxlabel('x')
    fig.supylabel("x''" if second_order else "x'")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def time_history_figure(path, runs, case):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    chosen = [r for c in controllers_in(runs) for r in runs if r.case == case and r.controller == c]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 6.5))
    t = chosen[0].arrays['t']
    desired = (case.lam * np.sin(t), case.lam * np.cos(t), -case.lam * np.sin(t))
    for ax, key, want, name in zip(axes, ('x', 'v', 'a'), desired, ("x", "x'", "x''")):
        ax.plot(t, want, color='black', ls='--', lw=0.8, label='desired')
        for run in chosen:
            ax.plot(run.arrays['t'], run.arrays[key], lw=0.7, label=label(run.controller))
        ax.set_ylabel(name)
    axes[0].legend(fontsize=7, ncol=5, loc='upper right')
    axes[-1].set_xlabel('t (s)')
    axes[0].set_title(f'Time histories, mu={case.mu:g}, L={case.lam:g}')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def series_cases(runs):
    cases = {run.case for run in runs}
    return {'L': sorted((c for c in cases if c.mu == 1.0), key=lambda c: c.lam),
            'mu': sorted((c for c in cases if c.lam == 5.0), key=lambda c: c.mu)}


def robustness_figure(path, runs):
    """Tracking error against the size of each perturbation a sweep varied."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    sized = sized_axes()
    axes_used = [a for a in sized if any(a in r.variant for r in runs)]
    fig, axes = plt.subplots(1, len(axes_used), squeeze=False, figsize=(4.5 * len(axes_used), 3.6))
    for ax, axis in zip(axes[0], axes_used):
        others = [a for a in run_axes() if a not in (axis, 'noise_seed')]
        lines = {}
        for r in runs:
            if any(a in r.variant for a in others):
                continue  # one axis at a time, the others nominal
            lines.setdefault((r.controller, r.case), []).append(
                (sized[axis].size(r.case, r.variant), r.metrics.rms_last20))
        for (controller, case), points in sorted(lines.items(), key=lambda item: str(item[0])):
            points.sort()
            ax.plot(*zip(*points), marker='o', label=f'{label(controller)} '
                    f'mu={case.mu:g} L={case.lam:g}')
        ax.set_xlabel(sized[axis].axis.title)
        ax.set_ylabel('RMS error / L, last 20 s')
        ax.set_yscale('log')
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def robustness_map_axes(runs):
    """The axes of the loop's non-idealities that a study varied, one at a time."""
    return [a for a in robustness_axes()
            if any(set(r.variant) - {'noise_seed'} == {a} for r in robustness_runs(runs))]


# The rows of a robustness map: (metric, label, (floor, ceiling) on the log scale: a
# diverged run at the top; the bound drawn, or None)
MAP_ROWS = (('rms_last20', 'x RMS error / L', (1e-9, 10.0), CONVERGED_RMS),
            ('vel_rms_last20', "x' RMS error / L", (1e-9, 10.0), CONVERGED_RMS),
            ('force_change_last20', 'force change a step, N', (1e-4, 1e4), None))


def robustness_map_figure(path, runs, axis):
    """One column per controller, one row per measure (x's and x''s RMS error / L, the
    force's change a step) of each case against the size of one non-ideality (the others
    nominal); a filled marker converged, a cross did not."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    runs = [r for r in robustness_runs(runs) if set(r.variant) - {'noise_seed'} <= {axis}
            and not (axis == 'force_limit' and not r.variant)]  # no limit: another axis
    controllers = controllers_in(runs)
    fig, axes = plt.subplots(len(MAP_ROWS), len(controllers), squeeze=False, sharey='row',
                             figsize=(3.2 * len(controllers) + 1.0, 3.0 * len(MAP_ROWS)))
    for row, (metric, title, limits, bound) in zip(axes, MAP_ROWS):
        for ax, controller in zip(row, controllers):
            map_panel(ax, [r for r in runs if r.controller == controller], axis, metric, limits)
            if bound is not None:
                ax.axhline(bound, color='gray', ls=':', lw=0.8)
            ax.set_yscale('log')
        row[0].set_ylabel(f'{title}, last 20 s')
    for ax, controller in zip(axes[0], controllers):
        ax.set_title(label(controller), fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel(run_axes()[axis].axis.title, fontsize=8)
    axes[0][-1].legend(fontsize=5, loc='center left', bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def map_panel(ax, runs, axis, metric, limits):
    """Each case's `metric` against the size of `axis`, a line a case."""
    by_case = {}
    for r in runs:
        by_case.setdefault(r.case, []).append(
            (run_axes()[axis].size(r.case, r.variant), r.metrics[metric],
             bool(r.metrics.converged)))
    for case, points in sorted(by_case.items(), key=lambda item: (item[0].mu, item[0].lam)):
        points.sort()
        size, value, ok = (np.array(column) for column in zip(*points))
        value = np.clip(np.nan_to_num(value.astype(float), nan=np.inf), *limits)  # diverged: inf
        line, = ax.plot(size, value, lw=0.8, label=f'mu={case.mu:g} L={case.lam:g}')
        ax.scatter(size[ok], value[ok], color=line.get_color(), s=12)
        ax.scatter(size[~ok], value[~ok], color=line.get_color(), marker='x', s=20)


def distribution_figure(path, groups):
    """The RMS errors of each group of repeated runs (seeds), as box plots."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = [f'{label(controller)} mu={case.mu:g} L={case.lam:g}\n{variant}'
             for case, controller, variant in groups]
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(groups)), 4.0))
    ax.boxplot([[r.metrics.rms_last20 for r in group] for group in groups.values()],
               whis=(5, 95), showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), names, fontsize=6)
    ax.set_ylabel('RMS error / L, last 20 s')
    ax.set_yscale('log')
    ax.set_title(f'Distribution over seeds ({sum(map(len, groups.values()))} runs; '
                 'whiskers 5-95%)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
