"""The report of a sweep: the paper's Tables 1-4 and Figures 4-8 from the bags, as
Markdown, CSV and PNG, with the paper's own Table 4 beside ours."""

import csv
import math
from pathlib import Path

import numpy as np

from .analysis import load_runs
from .closed_loop import simulate
from .dynamics import vdp_acceleration
from .metrics import CONVERGED_RMS, ZERO_FRACTION
from .sweep import PAPER_LAMS, PAPER_MUS, VARY_FIELDS, Case
from .timebase import time_grid

ORDER = ('pidoc', 'ff', 'fb', 'c')
LABEL = {'pidoc': 'PIDOC', 'ff': 'FF', 'fb': 'FB', 'c': 'C'}

# The paper's Table 4 (average absolute relative error), by case and controller.
_PAPER_T4_ROWS = {
    ('L', 1): (2.1379, 1.7199, 2.0618, 0.2225), ('L', 3): (0.3645, 0.4124, 0.4473, 0.2102),
    ('L', 5): (0.3884, 0.4245, 0.6694, 0.2128), ('L', 7): (0.4168, 0.4260, 0.7288, 0.3387),
    ('L', 9): (0.4232, 0.4264, 0.7408, 0.2788), ('mu', 1): (0.3884, 0.4245, 0.6694, 0.2056),
    ('mu', 3): (0.8889, 0.4306, 0.6327, 0.6590), ('mu', 5): (0.8819, 0.4353, 0.6387, 0.6074),
    ('mu', 7): (0.8782, 0.4425, 0.6432, 0.6345), ('mu', 9): (0.8757, 0.4443, 0.6466, 0.7101),
    ('mu', 10): (0.8748, 0.4847, 0.6481, 0.6690)}
PAPER_RELERR = {row: dict(zip(('c', 'ff', 'fb', 'pidoc'), values))
                for row, values in _PAPER_T4_ROWS.items()}


def paper_converges(controller, row):
    """What the paper's text reports: FF converges except at L = 1 and mu = 10, PIDOC
    converges for every L at mu = 1 and fails for mu != 1, FB and C fail."""
    series, value = row
    if controller == 'ff':
        return not (series == 'L' and value == 1 or series == 'mu' and value == 10)
    if controller == 'pidoc':
        return series == 'L' or value == 1
    return False


def rows_of(case):
    """The paper's table rows a case belongs to: ('L', L) at mu = 1, ('mu', mu) at L = 5."""
    rows = []
    if case.mu == 1.0 and case.lam in PAPER_LAMS:
        rows.append(('L', int(case.lam)))
    if case.lam == 5.0 and case.mu in PAPER_MUS:
        rows.append(('mu', int(case.mu)))
    return rows or [('case', f'mu={case.mu:g}, L={case.lam:g}')]


def row_label(row):
    series, value = row
    return {'L': f'L = {value}', 'mu': f'mu = {value}'}.get(series, str(value))


def fmt(value, digits=4):
    if value is None or isinstance(value, float) and not math.isfinite(value):
        return '-'
    return f'{value:.{digits}f}' if isinstance(value, float) else str(value)


def table_rows(runs):
    """[(row, {controller: run})] in the paper's order, then any other case."""
    by_row = {}
    for run in runs:
        for row in rows_of(run.case):
            by_row.setdefault(row, {})[run.controller] = run
    key = lambda r: ({'L': 0, 'mu': 1}.get(r[0], 2), str(r[1]).zfill(4))  # noqa: E731
    return [(row, by_row[row]) for row in sorted(by_row, key=key)]


def markdown_table(header, lines):
    out = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    out += ['| ' + ' | '.join(line) + ' |' for line in lines]
    return '\n'.join(out)


def write_csv(path, header, lines):
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(lines)


def controllers_in(runs):
    present = {run.controller for run in runs}
    return [c for c in ORDER if c in present] + sorted(present - set(ORDER))


def error_table(rows, controllers):
    header = ['case'] + [LABEL.get(c, c) for c in controllers]
    if 'pidoc' in controllers:
        header.append('PIDOC network')
    lines = []
    for row, cells in rows:
        line = [row_label(row)] + [fmt(cells[c].metrics['relerr']) if c in cells else '-'
                                   for c in controllers]
        if 'pidoc' in controllers:
            run = cells.get('pidoc')
            line.append(fmt(run.network_metrics['relerr']) if run and run.network_metrics
                        else '-')
        lines.append(line)
    return header, lines


def robust_table(rows, controllers):
    header = ['case', 'controller', 'RMS error / L (last 20 s)', 'radius error / L (last 20 s)',
              'time to 1% of L (s)', 'effort (int F^2 dt)', 'converged']
    lines = [[row_label(row), LABEL.get(c, c), fmt(m['rms_last20']),
              fmt(m['radius_err_last20']), fmt(m['converge_time_1pct'], 2),
              fmt(m['effort'], 1), 'yes' if m['converged'] else 'no']
             for row, cells in rows for c in controllers if c in cells
             for m in [cells[c].metrics]]
    return header, lines


def computation_table(rows, controllers):
    header = ['case', 'controller', 'loop wall (s)', 'control compute (s)', 'training (s)',
              'total (s)', 'total / FF']
    lines = []
    for row, cells in rows:
        ff_total = cells['ff'].timing['loop_wall_s'] if 'ff' in cells else float('nan')
        for c in controllers:
            if c not in cells:
                continue
            timing = cells[c].timing
            total = timing['loop_wall_s'] + timing['training_s']
            lines.append([row_label(row), LABEL.get(c, c), fmt(timing['loop_wall_s'], 3),
                          fmt(timing['control_compute_s'], 4), fmt(timing['training_s'], 1),
                          fmt(total, 3), fmt(total / ff_total, 2)])
    return header, lines


def comparison_table(rows, controllers):
    header = ['case', 'controller', 'paper relerr', 'our relerr', 'paper', 'ours', 'verdict']
    lines = []
    for row, cells in rows:
        if row not in PAPER_RELERR:
            continue
        for c in controllers:
            if c not in cells or c not in PAPER_RELERR[row]:
                continue
            run = cells[c]
            ours = run.network_metrics if c == 'pidoc' and run.network_metrics else run.metrics
            theirs_ok, ours_ok = paper_converges(c, row), run.metrics['converged']
            verdict = ('both converge' if theirs_ok and ours_ok else 'both fail'
                       if not theirs_ok and not ours_ok else 'disagree')
            lines.append([row_label(row), LABEL.get(c, c), fmt(PAPER_RELERR[row][c]),
                          fmt(ours['relerr']), 'converges' if theirs_ok else 'fails',
                          'converges' if ours_ok else 'fails', verdict])
    return header, lines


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
            ax.set_title(f'{LABEL.get(c, c)}  mu={case.mu:g}, L={case.lam:g}', fontsize=8)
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
    chosen = [r for c in ORDER for r in runs if r.case == case and r.controller == c]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 6.5))
    t = chosen[0].arrays['t']
    desired = (case.lam * np.sin(t), case.lam * np.cos(t), -case.lam * np.sin(t))
    for ax, key, want, name in zip(axes, ('x', 'v', 'a'), desired, ("x", "x'", "x''")):
        ax.plot(t, want, color='black', ls='--', lw=0.8, label='desired')
        for run in chosen:
            ax.plot(run.arrays['t'], run.arrays[key], lw=0.7, label=LABEL.get(run.controller))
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


def variant_label(variant):
    return ' '.join(f'{k}={v}' for k, v in variant.items() if k != 'noise_seed') or 'nominal'


def robustness_table(runs):
    """Every run of every case, nominal and varied, with its tracking error."""
    header = ['case', 'controller', 'variant', 'RMS error / L (last 20 s)',
              'radius error / L (last 20 s)', 'converged']
    key = lambda r: (r.case.mu, r.case.lam, ORDER.index(r.controller)  # noqa: E731
                     if r.controller in ORDER else 9, variant_label(r.variant))
    lines = [[f'mu={r.case.mu:g}, L={r.case.lam:g}', LABEL.get(r.controller, r.controller),
              variant_label(r.variant), fmt(r.metrics['rms_last20']),
              fmt(r.metrics['radius_err_last20']), 'yes' if r.metrics['converged'] else 'no']
             for r in sorted(runs, key=key)]
    return header, lines


NUMERIC_AXES = {'noise_std': lambda r, v: float(v.get('noise_std', 0.0)),
                'model_mu': lambda r, v: float(v.get('model_mu', r.case.mu)),
                'disturbance': lambda r, v: float(v['disturbance'].split(':')[1])
                if 'disturbance' in v else 0.0}


def robustness_figure(path, runs):
    """Tracking error against the size of each perturbation a sweep varied."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    axes_used = [a for a in NUMERIC_AXES if any(a in r.variant for r in runs)]
    fig, axes = plt.subplots(1, len(axes_used), squeeze=False, figsize=(4.5 * len(axes_used), 3.6))
    for ax, axis in zip(axes[0], axes_used):
        others = [a for a in VARY_FIELDS if a not in (axis, 'noise_seed')]
        lines = {}
        for r in runs:
            if any(a in r.variant for a in others):
                continue  # one axis at a time, the others nominal
            lines.setdefault((r.controller, r.case), []).append(
                (NUMERIC_AXES[axis](r, r.variant), r.metrics['rms_last20']))
        for (controller, case), points in sorted(lines.items(), key=lambda item: str(item[0])):
            points.sort()
            ax.plot(*zip(*points), marker='o', label=f'{LABEL.get(controller, controller)} '
                    f'mu={case.mu:g} L={case.lam:g}')
        ax.set_xlabel({'noise_std': 'sensor noise std', 'model_mu': "controller's model mu",
                       'disturbance': 'disturbance amplitude'}[axis])
        ax.set_ylabel('RMS error / L, last 20 s')
        ax.set_yscale('log')
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(run_dir, out_dir):
    """Analyse every bag under `run_dir`; write tables, figures and report.md to `out_dir`.
    Returns (number of runs analysed, problem lines, files written)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    every_run, problems = load_runs(run_dir)
    runs = [r for r in every_run if not r.variant]  # the paper's tables: its own setting
    varied = len(runs) < len(every_run)
    files = []
    controllers = controllers_in(runs)
    rows = table_rows(runs)
    tables = {
        'table4_relative_error': error_table(rows, controllers),
        'robust_metrics': robust_table(rows, controllers),
        'computation_time': computation_table(rows, controllers),
        'paper_comparison': comparison_table(rows, controllers),
    }
    if varied:
        tables['robustness'] = robustness_table(every_run)
    for name, (header, lines) in tables.items():
        write_csv(out / f'{name}.csv', header, lines)
        files.append(f'{name}.csv')
    figures = []
    if runs:
        for series, cases in series_cases(runs).items():
            for second, stem in ((False, 'phase'), (True, 'acceleration')):
                if cases:
                    name = f'{stem}_{series}.png'
                    portrait_figure(out / name, runs, controllers, cases, second)
                    figures.append(name)
        bench = Case(1.0, 5.0) if any(r.case == Case(1.0, 5.0) for r in runs) else runs[0].case
        time_history_figure(out / 'time_history_benchmark.png', runs, bench)
        figures.append('time_history_benchmark.png')
    if varied and any(a in r.variant for r in every_run for a in NUMERIC_AXES):
        robustness_figure(out / 'robustness.png', every_run)
        figures.append('robustness.png')
    files += figures
    text = report_markdown(run_dir, every_run, problems, tables, figures)
    (out / 'report.md').write_text(text)
    files.append('report.md')
    return len(every_run), problems, files


def report_markdown(run_dir, runs, problems, tables, figures):
    def table(name):
        header, lines = tables[name]
        return markdown_table(header, lines) if lines else '(no run)'
    parts = [
        f'# vdp-control report: {Path(run_dir).name}',
        f'{len(runs)} runs analysed from the bags in `{run_dir}`; nothing was simulated again.',
        '## Average absolute relative error (the paper\'s Table 4, eq. relerr)',
        table('table4_relative_error'),
        f'Mean over the samples of |(x - x_d) / x_d| for the plant\'s realized trajectory; '
        f'samples where |x_d| <= {ZERO_FRACTION:g} L (t = 0, where x_d = 0) are left out, '
        'every other sample counts, so the samples next to the zeros of x_d dominate. '
        '"PIDOC network" is the error of the network\'s own trajectory x_p, the number the '
        'paper reports for PIDOC.',
        '## Robust metrics',
        table('robust_metrics'),
        f'Converged: RMS error over the last 20 s below {CONVERGED_RMS:.0%} of L.',
        '## Computation time (the paper\'s Tables 1-3)',
        table('computation_time'),
        'Loop wall: the plant\'s wall time from step 0 to the end of the run; control '
        'compute: time spent in the controller computing its control law; training: the PIDOC '
        'network\'s training wall time from its checkpoint; total / FF relative to FF on '
        'the same case, as the paper\'s Table 3.',
        '## Against the paper',
        table('paper_comparison'),
        'The paper\'s verdicts are its text\'s: FF converges except at L = 1 and mu = 10, '
        'PIDOC converges for every L at mu = 1 and fails for mu != 1, FB and C fail. Ours '
        'use the RMS criterion above. For PIDOC, "our relerr" is the network\'s.',
    ]
    if 'robustness' in tables:
        parts += [
            '## Robustness and gains',
            table('robustness'),
            'Every run, the paper\'s setting ("nominal") and the variants a sweep added: sensor '
            'noise, force disturbances, a model mu that differs from the plant\'s, other gains '
            '(FB and C with \'lqr\' against \'cooper2017\'), PIDOC with feedback. The tables '
            'above hold the nominal runs only. robustness.png plots the error against each '
            'perturbation\'s size, one axis at a time.']
    parts += ['## Figures']
    parts += [f'![{name}]({name})' for name in figures]
    if problems:
        parts += ['## Bags skipped', '\n'.join(f'- {line}' for line in problems)]
    return '\n\n'.join(parts) + '\n'
