"""The report of a sweep: the paper's Tables 1-4 and Figures 4-8 from the bags, as
Markdown, CSV and PNG, with the paper's own Table 4 beside ours."""

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from ..axes import sized_axes
from ..study import Case
from .figures import (
    distribution_figure,
    portrait_figure,
    robustness_figure,
    robustness_map_axes,
    robustness_map_figure,
    series_cases,
    time_history_figure,
)
from .loading import load_runs
from .metrics import CONVERGED_RMS, HOLDS_FORCE_CHANGE, HOLDS_VELOCITY_RMS, ZERO_FRACTION
from .real_time import timing_figure, timing_table
from .runs import folder_list
from .tables import (
    comparison_table,
    computation_table,
    controllers_in,
    converged_share_table,
    distribution_table,
    error_table,
    markdown_table,
    repeated_groups,
    robust_table,
    robustness_table,
    table_rows,
    training_table,
    write_csv,
)


def write_report(run_dirs: str | Path | list, out_dir: str | Path, jobs: int = 1,
                 scheduler: str | None = None) -> tuple[int, list[str], list[str]]:
    """Analyse every bag under `run_dirs` (one folder or several), by `jobs` processes or
    on the Dask cluster at `scheduler`; write tables, figures and report.md to `out_dir`.
    Returns (number of runs analysed, problem lines, files written)."""
    run_dirs = folder_list(run_dirs)
    # Read first: a scheduler that does not answer is refused before anything is written.
    every_run, problems = load_runs(run_dirs, jobs, scheduler)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    repeated = repeated_groups(every_run)
    # the paper's tables: its own setting, of the runs that finished
    runs = [r for r in every_run if not r.variant and r.status == 'finished']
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
    if repeated:  # repeated runs (seeds) as distributions, the other variants one by one
        tables['distribution'] = distribution_table(repeated)
    grouped = {id(r) for group in repeated.values() for r in group}
    single = [r for r in every_run if id(r) not in grouped]  # the nominal ones too
    if any(r.variant or r.status == 'diverged' for r in single):  # every run, one by one
        tables['robustness'] = robustness_table(single)
    map_axes = robustness_map_axes(every_run)
    if map_axes:
        tables['converged_share'] = converged_share_table(every_run)
    trained = training_table(every_run)
    if trained[1]:
        tables['training'] = trained
    timed = [r for r in every_run if r.wall_clock]
    if timed:
        tables['timing'] = timing_table(every_run)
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
    if varied and any(a in r.variant for r in every_run for a in sized_axes()):
        robustness_figure(out / 'robustness.png', every_run)
        figures.append('robustness.png')
    for axis in map_axes:
        robustness_map_figure(out / f'robustness_map_{axis}.png', every_run, axis)
        figures.append(f'robustness_map_{axis}.png')
    if repeated:
        distribution_figure(out / 'distribution.png', repeated)
        figures.append('distribution.png')
    for run in timed:
        timing_figure(out / f'timing_{run.name}.png', run)
        figures.append(f'timing_{run.name}.png')
    files += figures
    text = report_markdown(run_dirs, every_run, problems, tables, figures)
    (out / 'report.md').write_text(text)
    files.append('report.md')
    return len(every_run), problems, files


@dataclass(frozen=True)
class Section:
    """A section of report.md: the table (its CSV's stem), the heading, what it says."""

    table: str
    title: str
    description: str


# In the order report.md gives them; a section whose table the study has no run for is left out.
SECTIONS = (
    Section('table4_relative_error', "Average absolute relative error (the paper's Table 4, "
            'eq. relerr)',
            "Mean over the samples of |(x - x_d) / x_d| for the plant's realized trajectory; "
            f'samples where |x_d| <= {ZERO_FRACTION:g} L (t = 0, where x_d = 0) are left out, '
            'every other sample counts, so the samples next to the zeros of x_d dominate. '
            '"PIDOC network" is the error of the network\'s own trajectory x_p, the number the '
            'paper reports for PIDOC.'),
    Section('robust_metrics', 'Robust metrics',
            f'Converged: RMS error over the last 20 s below {CONVERGED_RMS:.0%} of L.'),
    Section('computation_time', "Computation time (the paper's Tables 1-3)",
            "Loop wall: the plant's wall time from step 0 to the end of the run; control "
            'compute: time spent in the controller computing its control law (per step: the '
            "MPC's solve, a network's inference); training: the PIDOC network's or the DPC "
            "policy's training wall time from its checkpoint; total / FF relative to FF on "
            "the same case, as the paper's Table 3."),
    Section('training', 'Training of the learned feedback policies',
            "Each checkpoint the runs used: its training's wall and CPU time, the samples "
            'it took (DPC: every step of every rollout through the model; RL: environment '
            'steps) and the error it reached on its own validation set, as each defines it '
            '(docs/dpc.md, docs/rl.md). The runs\' own errors are in the tables above.'),
    Section('paper_comparison', 'Against the paper',
            "The paper's verdicts are its text's: FF converges except at L = 1 and mu = 10, "
            'PIDOC converges for every L at mu = 1 and fails for mu != 1, FB and C fail. Ours '
            'use the RMS criterion above. For PIDOC, "our relerr" is the network\'s.'),
    Section('robustness', 'Robustness and gains',
            'Every run, the paper\'s setting ("nominal") and the variants a sweep added: sensor '
            'noise, force disturbances, a model mu that differs from the plant\'s, other gains '
            "(FB and C with 'lqr' against 'cooper2017'), PIDOC with feedback. The tables "
            "above hold the nominal runs only. Converged is the paper's criterion (x "
            "alone); x' RMS error, force change a step and the share at the force limit "
            'are over the last 20 s; holds needs converged, x\' within '
            f'{HOLDS_VELOCITY_RMS:.0%} of L and a force change within {HOLDS_FORCE_CHANGE:g} '
            "times C's in the same case and loop ('-': no C run to judge it by; "
            'docs/robustness.md). robustness.png plots the error against each '
            "perturbation's size, one axis at a time."),
    Section('converged_share', 'The robustness map: loops that are not ideal',
            "Each perturbation of the loop, relative to the case where the case sets its "
            "scale: the controller's model of mu over the plant's (model_mu/mu), sensor "
            "noise std, the delay in steps before a command acts, and the actuator's force "
            "limit over the largest force the case's nominal feed-forward needs "
            '(force_limit/F_ff, from x_d alone). A cell is the share of the cases that '
            f'converged (RMS error over the last 20 s below {CONVERGED_RMS:.0%} of L), the '
            'share that hold (as in the table above), and the worst RMS errors / L of x and '
            "x' and the worst force change a step among them; effort counts the force the "
            "actuator applied. robustness_map_<axis>.png plots each case against one "
            "perturbation's size."),
    Section('distribution', 'Distributions over repeated runs',
            'Runs of the same case, controller and variant that differ only in their noise '
            'seed, as one row: the RMS error / L over the last 20 s, its mean, standard '
            'deviation and percentiles over the seeds, and the share of runs that converged. '
            "distribution.png shows each group's errors."),
    Section('timing', 'On the wall clock: latency, late steps and what they cost',
            'Runs whose plant stepped on the wall clock, every dt / real_time_factor, '
            'holding the newest command that had arrived. Latency: from the publication of '
            'a state to the arrival at the plant of the command answering it, both on the '
            "plant's steady clock. A late step is one whose own command had not arrived by "
            'its tick: it held an older one. Tick lag: how far behind its schedule the '
            "plant's own tick ran; rate kept: the share of its target rate the plant kept "
            '(below 100%, the plant itself could not keep up). The last column is the '
            'lockstep run of the same case, controller and loop, where the sweep has it. '
            "timing_<run>.png shows each run's latency histogram and the age of the command "
            'each step held.'),
)


BACKEND_WORDS = {'dds': 'over DDS', 'direct': 'on the direct backend'}


def backends_line(runs) -> str:
    """Which backend the study's runs used: 'All 40 ran over DDS.', or each's share.  A
    direct bag equals the DDS bag message for message; the wall-clock columns (the loop's
    wall time) are its own."""
    counts = Counter(run.backend for run in runs)
    if len(counts) <= 1:
        backend = next(iter(counts), 'dds')
        return f'All {len(runs)} ran {BACKEND_WORDS.get(backend, backend)}.'
    return 'Of them, ' + ', '.join(f'{n} ran {BACKEND_WORDS.get(b, b)}'
                                   for b, n in sorted(counts.items())) + '.'


def report_markdown(run_dirs, runs, problems, tables, figures):
    folders = ', '.join(f'`{folder}`' for folder in run_dirs)
    parts = [
        f"# vdp-control report: {' + '.join(Path(folder).name for folder in run_dirs)}",
        f'{len(runs)} runs analysed from the bags in {folders}; nothing was simulated again. '
        + backends_line(runs)]
    for section in SECTIONS:
        if section.table in tables:
            header, lines = tables[section.table]
            parts += [f'## {section.title}',
                      markdown_table(header, lines) if lines else '(no run)',
                      section.description]
    parts += ['## Figures']
    parts += [f'![{name}]({name})' for name in figures]
    if problems:
        parts += ['## Bags skipped', '\n'.join(f'- {line}' for line in problems)]
    return '\n\n'.join(parts) + '\n'
