"""The report's tables as (header, lines) of strings: the paper's Tables 1-4, the robust
metrics, the comparison with the paper and the robustness table."""

import csv
import math
from pathlib import Path

import numpy as np

from ..axes import robustness_axes
from ..controllers import label
from ..study import PAPER_LAMS, PAPER_MUS, relative_label, variant_label
from .metrics import HOLDS_REFERENCE, holds
from .training import training_summary

ORDER = ('pidoc', 'ff', 'fb', 'c')  # the paper's column order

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
    header = ['case'] + [label(c) for c in controllers]
    if 'pidoc' in controllers:
        header.append('PIDOC network')
    lines = []
    for row, cells in rows:
        line = [row_label(row)] + [fmt(cells[c].metrics.relerr) if c in cells else '-'
                                   for c in controllers]
        if 'pidoc' in controllers:
            run = cells.get('pidoc')
            line.append(fmt(run.network_metrics.relerr) if run and run.network_metrics
                        else '-')
        lines.append(line)
    return header, lines


# The loop's quality beside the position error, the same columns in every table that has them.
QUALITY_HEADER = ["x' RMS error / L (last 20 s)", 'force change a step (N, last 20 s)',
                  'at the force limit (share of steps, last 20 s)']


def quality_cells(metrics) -> list[str]:
    return [fmt(metrics.vel_rms_last20), fmt(metrics.force_change_last20, 3),
            fmt(metrics.at_limit_last20, 3)]


def robust_table(rows, controllers):
    header = ['case', 'controller', 'RMS error / L (last 20 s)', 'radius error / L (last 20 s)',
              'time to 1% of L (s)', 'effort (int F^2 dt)', 'converged', *QUALITY_HEADER]
    lines = [[row_label(row), label(c), fmt(m.rms_last20),
              fmt(m.radius_err_last20), fmt(m.converge_time_1pct, 2),
              fmt(m.effort, 1), 'yes' if m.converged else 'no', *quality_cells(m)]
             for row, cells in rows for c in controllers if c in cells
             for m in [cells[c].metrics]]
    return header, lines


def computation_table(rows, controllers):
    header = ['case', 'controller', 'loop wall (s)', 'control compute (s)',
              'compute per step (ms)', 'training (s)', 'total (s)', 'total / FF']
    lines = []
    for row, cells in rows:
        ff_total = cells['ff'].timing['loop_wall_s'] if 'ff' in cells else float('nan')
        for c in controllers:
            if c not in cells:
                continue
            timing = cells[c].timing
            total = timing['loop_wall_s'] + timing['training_s']
            steps = timing.get('control_steps') or float('nan')
            lines.append([row_label(row), label(c), fmt(timing['loop_wall_s'], 3),
                          fmt(timing['control_compute_s'], 4),
                          fmt(timing['control_compute_s'] / steps * 1e3, 4),
                          fmt(timing['training_s'], 1),
                          fmt(total, 3), fmt(total / ff_total, 2)])
    return header, lines


def training_table(runs):
    """A row per checkpoint of a learned feedback policy among the runs: its training's
    cost in time and samples, and the error it reached, each as its package counts it."""
    header = ['controller', 'checkpoint', 'wall (s)', 'CPU (s)', 'samples', 'samples are',
              'error reached', 'error is']
    seen, lines = set(), []
    for run in runs:
        key = (run.controller, run.timing.get('checkpoint', ''))
        summary = None if key in seen else training_summary(*key)
        seen.add(key)
        if summary:
            lines.append([label(run.controller), Path(key[1]).name, fmt(summary.wall_s, 0),
                          fmt(summary.cpu_s, 0), str(summary.samples), summary.samples_are,
                          f'{summary.error:.4g}', summary.error_is])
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
            theirs_ok, ours_ok = paper_converges(c, row), run.metrics.converged
            verdict = ('both converge' if theirs_ok and ours_ok else 'both fail'
                       if not theirs_ok and not ours_ok else 'disagree')
            lines.append([row_label(row), label(c), fmt(PAPER_RELERR[row][c]),
                          fmt(ours.relerr), 'converges' if theirs_ok else 'fails',
                          'converges' if ours_ok else 'fails', verdict])
    return header, lines


def references(runs):
    """{(case, variant label): metrics} of the reference controller's runs (HOLDS_REFERENCE),
    against which the "holds" verdict measures each run's force change."""
    return {(r.case, relative_label(r.case, r.variant)): r.metrics for r in runs
            if r.controller == HOLDS_REFERENCE}


def verdict_holds(run, refs) -> bool | None:
    if run.status != 'finished':
        return False
    return holds(run.metrics, refs.get((run.case, relative_label(run.case, run.variant))))


def yes_no(value: bool | None) -> str:
    return '-' if value is None else 'yes' if value else 'no'


def robustness_table(runs):
    """Every run of every case, nominal and varied, with its tracking error, the paper's
    position-only "converged" and the loop's verdict "holds"."""
    refs = references(runs)
    header = ['case', 'controller', 'variant', 'RMS error / L (last 20 s)',
              'radius error / L (last 20 s)', 'effort (integral of the applied F^2)',
              'converged', *QUALITY_HEADER, 'holds']  # converged: the paper's, x alone
    key = lambda r: (r.case.mu, r.case.lam, ORDER.index(r.controller)  # noqa: E731
                     if r.controller in ORDER else 9, relative_label(r.case, r.variant))
    lines = [[f'mu={r.case.mu:g}, L={r.case.lam:g}', label(r.controller),
              relative_label(r.case, r.variant), fmt(r.metrics.rms_last20),
              fmt(r.metrics.radius_err_last20), fmt(r.metrics.effort, 1),
              'yes' if r.metrics.converged else 'no' if r.status == 'finished' else r.status,
              *quality_cells(r.metrics), yes_no(verdict_holds(r, refs))]
             for r in sorted(runs, key=key)]
    return header, lines


def repeated_groups(runs):
    """{(case, controller, variant label): [runs]} of the runs that differ only in their
    noise seed, where there are several (a Monte Carlo study)."""
    groups = {}
    for run in runs:
        if 'noise_seed' in run.variant:
            key = (run.case, run.controller, variant_label(run.variant))
            groups.setdefault(key, []).append(run)
    return {key: group for key, group in sorted(groups.items(), key=lambda item: (
        item[0][0].mu, item[0][0].lam, item[0][1], item[0][2])) if len(group) > 1}


def distribution_table(groups):
    header = ['case', 'controller', 'variant', 'runs', 'mean RMS error / L', 'std', 'p5',
              'median', 'p95', 'converged share']
    lines = []
    for (case, controller, variant), group in groups.items():
        errors = np.array([r.metrics.rms_last20 for r in group])
        p5, median, p95 = np.percentile(errors, [5, 50, 95])
        converged = np.mean([bool(r.metrics.converged) for r in group])
        lines.append([f'mu={case.mu:g}, L={case.lam:g}', label(controller), variant,
                      str(len(group)), fmt(float(errors.mean())), fmt(float(errors.std())),
                      fmt(float(p5)), fmt(float(median)), fmt(float(p95)),
                      fmt(float(converged), 3)])
    return header, lines


def robustness_runs(runs):
    """The runs of a robustness study: nominal, or varied on the loop's non-idealities
    alone (axes.py's robustness axes), with their seeds."""
    return [r for r in runs
            if set(r.variant) <= {*robustness_axes(), 'noise_seed'}]


def converged_share_table(runs):
    """For each perturbation (relative to the case: model_mu/mu, force_limit/F_ff) and each
    controller, how many of its cases converged (the paper's criterion) and how many hold
    (metrics.holds; '-' without the reference controller to judge the force by), and the
    worst RMS errors / L of x and x' and the worst force change a step among them."""
    runs = robustness_runs(runs)
    refs = references(runs)
    controllers = controllers_in(runs)
    cells = {}
    for r in runs:
        cells.setdefault(relative_label(r.case, r.variant), {}).setdefault(
            r.controller, []).append(r)
    header = ['perturbation'] + [label(c) for c in controllers]
    order = sorted(cells, key=lambda name: (name != 'nominal', name.count('='), name))
    lines = []
    for name in order:
        row = [name]
        for c in controllers:
            group = cells[name].get(c, [])
            done = sum(bool(r.metrics.converged) for r in group)
            held = [verdict_holds(r, refs) for r in group]
            diverged = sum(r.status == 'diverged' for r in group)
            finished = [r.metrics for r in group if r.status != 'diverged']
            worst = {name: max((getattr(m, name) for m in finished), default=float('nan'))
                     for name in ('rms_last20', 'vel_rms_last20', 'force_change_last20')}
            note = (f"worst {fmt(worst['rms_last20'])}, x' {fmt(worst['vel_rms_last20'])}, "
                    f"force change {fmt(worst['force_change_last20'], 3)} N") + \
                (f', {diverged} diverged' if diverged else '')
            unjudged = sum(h is None for h in held)  # no reference run in that case
            held_text = '-' if group and unjudged == len(group) else \
                f'{sum(h is True for h in held)}/{len(group)}' + \
                (f', {unjudged} not judged' if unjudged else '')
            row.append(f'converged {done}/{len(group)}, holds {held_text} ({note})'
                       if group else '-')
        lines.append(row)
    return header, lines
