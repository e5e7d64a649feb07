"""Sweeps: many runs of the loop in parallel, each in its own ROS domain, with an index.

The paper's grid is the benchmark (L = 5, mu = 1), L in {1, 3, 5, 7, 9} at mu = 1
and mu in {1, 3, 5, 7, 9, 10} at L = 5: ten distinct cases, for each controller.
"""

import csv
import os
import threading
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .bag import custom_data
from .launcher import RunConfig, run
from .registry import CONTROLLERS
from .timebase import time_grid
from .validation import ParameterError, finite_number, one_of

PAPER_LAMS = (1.0, 3.0, 5.0, 7.0, 9.0)
PAPER_MUS = (1.0, 3.0, 5.0, 7.0, 9.0, 10.0)
INDEX_FIELDS = ('name', 'controller', 'mu', 'lam', 't_end', 'dt', 'status', 'reason', 'steps',
                'wall_s', 'bag')
GRID_KEYS = ('cases', 'mu', 'lam', 'controllers', 't_end', 'dt')


@dataclass(frozen=True)
class Case:
    mu: float
    lam: float


def paper_cases():
    cases = [Case(1.0, lam) for lam in PAPER_LAMS] + [Case(mu, 5.0) for mu in PAPER_MUS]
    return list(dict.fromkeys(cases))  # the benchmark case appears in both series once


@dataclass
class SweepSpec:
    cases: list
    controllers: list = field(default_factory=lambda: ['ff', 'fb', 'c', 'pidoc'])
    t_end: float = 50.0
    dt: float = 0.01

    def validated(self):
        if not self.cases:
            raise ParameterError('cases: the grid has no case')
        if not self.controllers:
            raise ParameterError('controllers: the grid has no controller')
        for controller in self.controllers:
            one_of('controllers', controller, tuple(CONTROLLERS))
        for case in self.cases:
            finite_number('mu', case.mu, nonnegative=True)
            finite_number('lam', case.lam, positive=True)
        time_grid(self.dt, self.t_end)
        return self

    def runs(self):
        """(name, controller, case) of every run, cases outermost."""
        return [(run_name(controller, case), controller, case)
                for case in self.cases for controller in self.controllers]


def run_name(controller, case):
    return f'{controller}_mu{case.mu:g}_lam{case.lam:g}'


def _numbers(name, values):
    if not isinstance(values, list):
        values = [values]
    return [finite_number(name, value) for value in values]


def grid_from_mapping(mapping, source):
    """A SweepSpec from a grid file's mapping: `cases: [{mu, lam}, ...]`, or `mu` and `lam`
    lists (all their combinations), with optional `controllers`, `t_end`, `dt`."""
    if not isinstance(mapping, dict):
        raise ParameterError(f'grid: {source} must hold a mapping with keys {", ".join(GRID_KEYS)}')
    unknown = sorted(set(mapping) - set(GRID_KEYS))
    if unknown:
        raise ParameterError(f"grid: unknown key {unknown[0]!r} in {source}; allowed: "
                             f"{', '.join(GRID_KEYS)}")
    if 'cases' in mapping:
        entries = mapping['cases'] or []
        if not all(isinstance(e, dict) and set(e) == {'mu', 'lam'} for e in entries):
            raise ParameterError(f'cases: every case in {source} must be {{mu: .., lam: ..}}')
        cases = [Case(*_numbers('mu', e['mu']), *_numbers('lam', e['lam'])) for e in entries]
    else:
        cases = [Case(mu, lam) for mu in _numbers('mu', mapping.get('mu', 1.0))
                 for lam in _numbers('lam', mapping.get('lam', 5.0))]
    spec = SweepSpec(cases=cases)
    if 'controllers' in mapping:
        spec.controllers = [str(c) for c in mapping['controllers']]
    spec.t_end = finite_number('t_end', mapping.get('t_end', spec.t_end), positive=True)
    spec.dt = finite_number('dt', mapping.get('dt', spec.dt), positive=True)
    return spec.validated()


def load_grid(path):
    try:
        with open(path) as stream:
            mapping = yaml.safe_load(stream)
    except OSError as error:
        raise ParameterError(f'grid: cannot read {path}: {error.strerror}') from None
    except yaml.YAMLError:
        raise ParameterError(f'grid: {path} is not valid YAML') from None
    return grid_from_mapping(mapping, path)


def finished_bag(path):
    """Whether `path` holds the complete bag of a finished run."""
    try:
        custom = custom_data(path)
    except (OSError, KeyError, TypeError, ValueError):
        return False
    status, recorder = custom.get('vdp.status') or {}, custom.get('vdp.recorder') or {}
    return status.get('state') == 'finished' and recorder.get('complete') is True


def read_index(out):
    path = Path(out, 'index.csv')
    if not path.exists():
        return {}
    with open(path, newline='') as stream:
        return {row['name']: row for row in csv.DictReader(stream)}


def write_index(out, rows):
    path = Path(out, 'index.csv')
    with open(path.with_suffix('.tmp'), 'w', newline='') as stream:
        writer = csv.DictWriter(stream, INDEX_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    path.with_suffix('.tmp').replace(path)  # never a half-written index


def index_row(row, future):
    """The index row of a run from its finished future."""
    try:
        result = future.result()
    except Exception as error:  # noqa: BLE001 - one broken run must not end the sweep
        return {**row, 'status': 'failed', 'reason': str(error), 'steps': 0, 'wall_s': ''}
    return {**row, 'status': result.status, 'reason': result.reason, 'steps': result.steps,
            'wall_s': f'{result.wall_s:.3f}'}


def sweep(spec, out, jobs=None, progress=True):
    """Run every run of `spec` under `out`, `jobs` at a time; skip those already finished.
    Returns the index rows (also written to out/index.csv)."""
    from tqdm import tqdm
    spec.validated()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs or os.cpu_count() or 1
    previous = read_index(out)
    rows, todo = {}, []
    for name, controller, case in spec.runs():
        row = {'name': name, 'controller': controller, 'mu': case.mu, 'lam': case.lam,
               't_end': spec.t_end, 'dt': spec.dt, 'bag': str(out / name)}
        if finished_bag(out / name):
            old = previous.get(name, {})
            rows[name] = {**row, 'status': 'finished', 'reason': 'kept from an earlier sweep',
                          'steps': old.get('steps', ''), 'wall_s': old.get('wall_s', '')}
        else:
            todo.append((row, RunConfig(bag=str(out / name), controller=controller,
                                        mu=case.mu, lam=case.lam, t_end=spec.t_end,
                                        dt=spec.dt, overwrite=True)))
    failed = 0
    bar = tqdm(total=len(todo), unit='run', desc='sweep', disable=not progress)
    interrupt = threading.Event()
    pool = ThreadPoolExecutor(max_workers=jobs)
    futures = {pool.submit(run, config, interrupt): row for row, config in todo}
    try:
        for future in as_completed(futures):
            row = futures[future]
            rows[row['name']] = index_row(row, future)
            if rows[row['name']]['status'] != 'finished':
                failed += 1
                bar.write(f"failed: {row['name']}: {rows[row['name']]['reason']}")
            bar.update()
            bar.set_postfix(failed=failed)
            write_index(out, [rows[name] for name, _, _ in spec.runs() if name in rows])
    except KeyboardInterrupt:
        # Stop the runs under way (their bags are closed, marked incomplete), start no other.
        interrupt.set()
        pool.shutdown(wait=True, cancel_futures=True)
        for future, row in futures.items():
            if future.done() and not future.cancelled() and row['name'] not in rows:
                rows[row['name']] = index_row(row, future)
        write_index(out, [rows[name] for name, _, _ in spec.runs() if name in rows])
        raise
    finally:
        pool.shutdown(wait=True)
        bar.close()
    ordered = [rows[name] for name, _, _ in spec.runs()]
    write_index(out, ordered)
    return ordered
