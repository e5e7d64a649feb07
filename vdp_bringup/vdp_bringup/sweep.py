"""Sweeps: many runs of the loop in parallel, each in its own ROS domain, with an index.
What a sweep varies (cases, the paper's grid, variant axes) is in study.py."""

import csv
import fcntl
import itertools
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from vdp_plant.bag_storage import DEFAULT_COMPRESSION
from vdp_plant.errors import ParameterError
from vdp_plant.progress import progress_bar
from vdp_plant.timebase import time_grid
from vdp_plant.validation import check, finite_number, one_of

from .analysis.metrics import RunMetrics
from .analysis.runs import analyzed_or_problem
from .axes import run_axes
from .controllers import NODE_CONTROLLERS
from .launcher import RunConfig, read_outcome, run
from .launcher.persistent import GraphPool
from .launcher.result import measured
from .study import (
    Case,
    Variant,
    apply_variant,
    axis_values,
    run_name,
    variant_for,
)

PAPER_CONTROLLERS = ('ff', 'fb', 'c', 'pidoc')  # the paper's, a sweep's default
# Every metric of a finished or diverged run, from its bag (analysis/metrics.py's RunMetrics)
METRIC_FIELDS = tuple(f.name for f in fields(RunMetrics))
INDEX_FIELDS = ('name', 'controller', 'mu', 'lam', 'variant', 't_end', 'dt', 'status', 'reason',
                'steps', 'wall_s', 'bag', 'warnings') + METRIC_FIELDS
GRID_KEYS = ('cases', 'mu', 'lam', 'controllers', 't_end', 'dt', 'vary', 'variants', 'backend')


@dataclass
class SweepSpec:
    cases: list
    controllers: list = field(default_factory=lambda: list(PAPER_CONTROLLERS))
    t_end: float = 50.0
    dt: float = 0.01
    vary: dict = field(default_factory=dict)  # {axis: [values]}, every combination is run
    # [{axis: value, ...}]: each run beside the nominal (with every combination of `vary`),
    # e.g. each perturbation alone and all of them together
    variants: list = field(default_factory=list)
    compression: str = DEFAULT_COMPRESSION  # of every bag's chunks
    backend: str = 'dds'  # of every run (axes.py), unless `vary` or a variant sets it

    def validated(self) -> 'SweepSpec':
        if not self.cases:
            raise ParameterError('cases: the grid has no case')
        if not self.controllers:
            raise ParameterError('controllers: the grid has no controller')
        for controller in self.controllers:
            one_of('controllers', controller, tuple(NODE_CONTROLLERS))
        time_grid(self.dt, self.t_end)
        for axis, values in self.vary.items():
            one_of('vary', axis, tuple(run_axes()))
            if not isinstance(values, list) or not values:
                raise ParameterError(f'vary: {axis} needs a list of values, got {values!r}')
        for variant in self.variants:
            if not isinstance(variant, dict) or not variant:
                raise ParameterError(f'variants: each must map axes to one value each, got '
                                     f'{variant!r}')
            for axis in variant:
                one_of('variants', axis, tuple(run_axes()))
        for _, controller, case, variant in self.runs():
            config_for(controller, case, variant, self, 'check').validated()
        return self

    def runs(self) -> list[tuple[str, str, Case, Variant]]:
        """(name, controller, case, variant) of every run: cases outermost, then variants,
        then controllers.  A variant is the ((axis, value), ...) that means something for
        that controller, so each distinct run appears once."""
        product = list(itertools.product(*([(axis, value) for value in values]
                                           for axis, values in self.vary.items())))
        combos = product + [combo + tuple(variant.items()) for variant in self.variants
                            for combo in product]
        runs = {}
        for case in self.cases:
            for combo in combos:
                for controller in self.controllers:
                    variant = variant_for(controller, combo)
                    name = run_name(controller, case, variant)
                    runs.setdefault(name, (name, controller, case, variant))
        return list(runs.values())


def config_for(controller: str, case: Case, variant: Variant, spec: 'SweepSpec',
               bag: str | Path) -> RunConfig:
    """The RunConfig of one run of a sweep."""
    return apply_variant(RunConfig(bag=str(bag), controller=controller, mu=case.mu,
                                   lam=case.lam, t_end=spec.t_end, dt=spec.dt, overwrite=True,
                                   compression=spec.compression, backend=spec.backend),
                         variant)


def _numbers(name, values):
    if not isinstance(values, list):
        values = [values]
    return [finite_number(name, value) for value in values]


def grid_from_mapping(mapping: Any, source: str) -> 'SweepSpec':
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
    if 'vary' in mapping:
        if not isinstance(mapping['vary'], dict):
            raise ParameterError(f'vary: must map axes to lists of values in {source}')
        spec.vary = {axis: axis_values(axis, values if isinstance(values, list) else [values])
                     for axis, values in mapping['vary'].items()}
    if 'variants' in mapping:
        spec.variants = mapping['variants'] if isinstance(mapping['variants'], list) \
            else [mapping['variants']]
    if 'controllers' in mapping:
        spec.controllers = [str(c) for c in mapping['controllers']]
    spec.backend = run_axes()['backend'].parse(mapping.get('backend', spec.backend))
    spec.t_end = check('t_end', mapping.get('t_end', spec.t_end))
    spec.dt = check('dt', mapping.get('dt', spec.dt))
    return spec.validated()


def load_grid(path: str | Path) -> 'SweepSpec':
    try:
        with open(path) as stream:
            mapping = yaml.safe_load(stream)
    except OSError as error:
        raise ParameterError(f'grid: cannot read {path}: {error.strerror}') from None
    except yaml.YAMLError:
        raise ParameterError(f'grid: {path} is not valid YAML') from None
    return grid_from_mapping(mapping, path)


def finished_bag(path: str | Path) -> bool:
    """Whether `path` holds the complete bag of a finished run."""
    status, recorder, _ = read_outcome(path)
    return (status or {}).get('state') == 'finished' and (recorder or {}).get('complete') is True


def read_index(out):
    path = Path(out, 'index.csv')
    if not path.exists():
        return {}
    with open(path, newline='') as stream:
        return {row['name']: row for row in csv.DictReader(stream)}


# The index is written whole: after every run, a sweep of n runs wrote n^2 / 2 rows (10,000
# runs: ~5 minutes of the sweep's thread).  It is written after the first run, then at
# most this often, and whenever the sweep ends, by an interrupt or an error too; the bags are
# there before their rows.
INDEX_PERIOD_S = 1.0


def write_index(out, rows):
    path = Path(out, 'index.csv')
    with open(path.with_suffix('.tmp'), 'w', newline='') as stream:
        writer = csv.DictWriter(stream, INDEX_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    path.with_suffix('.tmp').replace(path)  # never a half-written index


def metric_columns(metrics: RunMetrics | None) -> dict:
    """The index's metric columns of a run ('' where it has none: it failed)."""
    return {name: '' if metrics is None else str(metrics[name]) for name in METRIC_FIELDS}


def kept_metric_columns(old: dict, bag: Path) -> dict:
    """The metric columns of a finished run kept from an earlier sweep: its old row's,
    or its bag's where that row has none (an index written before they were)."""
    if all(old.get(name, '') != '' for name in METRIC_FIELDS):
        return {name: old[name] for name in METRIC_FIELDS}
    analyzed = analyzed_or_problem(bag)
    return metric_columns(None if isinstance(analyzed, str) else analyzed.metrics)


def index_row(row, collect, future):
    """The index row of a run from its finished future (`collect` gives its RunResult);
    None for a run a stopped sweep never started."""
    try:
        result = collect(future, row['bag'])
    except Exception as error:  # noqa: BLE001 - one broken run must not end the sweep
        return {**row, 'status': 'failed', 'reason': str(error) or type(error).__name__,
                'steps': 0, 'wall_s': ''}
    if result is None:
        return None
    warnings = result.warnings + ([f'stacks in {result.stacks}'] if result.stacks else [])
    return {**row, 'status': result.status, 'reason': result.reason, 'steps': result.steps,
            'wall_s': f'{result.wall_s:.3f}', 'warnings': '; '.join(warnings),
            **metric_columns(result.metrics)}


def plan(spec, out):
    """(rows, todo): the index rows of the runs whose finished bags are kept, by name, and
    (row, RunConfig) of every run still to do."""
    previous = read_index(out)
    rows, todo = {}, []
    for name, controller, case, variant in spec.runs():
        config = config_for(controller, case, variant, spec, out / name)
        row = {'name': name, 'controller': controller, 'mu': case.mu, 'lam': case.lam,
               'variant': ' '.join(f'{axis}={value}' for axis, value in variant),
               't_end': spec.t_end, 'dt': config.dt, 'bag': str(out / name)}
        if finished_bag(out / name):
            old = previous.get(name, {})
            rows[name] = {**row, 'status': 'finished', 'reason': 'kept from an earlier sweep',
                          'steps': old.get('steps', ''), 'wall_s': old.get('wall_s', ''),
                          **kept_metric_columns(old, out / name)}
        else:
            todo.append((row, config))
    return rows, todo


class SweepIndex:
    """The index rows of a sweep by run name, written in the sweep's order: after the
    first run, then at most every INDEX_PERIOD_S, and when the sweep ends."""

    def __init__(self, out, names, rows):
        self.out, self.names, self.rows = out, names, rows
        self.written = 0.0  # when the index was last written

    def ordered(self):
        return [self.rows[name] for name in self.names if name in self.rows]

    def record(self, runner, row, future):
        """The row of the run of `future`, put in (None for a run a stopped sweep never
        started); its future is released only then: a Ctrl-C before the row is in collects
        the run again (its bag written into place again), which a released future could
        not be."""
        done = index_row(row, runner.collect, future)
        if done is not None:
            self.rows[row['name']] = done
        runner.release(future)
        return done

    def missing(self, row):
        return row['name'] not in self.rows

    def write_when_due(self):
        if time.monotonic() - self.written >= INDEX_PERIOD_S:
            self.write()

    def write(self):
        write_index(self.out, self.ordered())
        self.written = time.monotonic()


def run_all(runner, todo, index, bar):
    """Submit every (row, RunConfig) of `todo` to `runner` and record each run's row in
    `index` as it ends, on the progress bar too; a Ctrl-C stops the runs under way and
    records those that have ended, then goes on up."""
    futures = {runner.submit(config): row for row, config in todo}
    failed = 0
    try:
        for future in runner.as_completed(list(futures)):
            done = index.record(runner, futures[future], future)
            if done is None:
                continue
            if done['status'] != 'finished':
                failed += 1
                bar.write(f"failed: {done['name']}: {done['reason']}")
            elif done.get('warnings'):
                bar.write(f"warning: {done['name']}: {done['warnings']}")
            bar.update()
            bar.set_postfix(failed=failed)
            index.write_when_due()
    except KeyboardInterrupt:
        runner.stop(list(futures))
        for future, row in futures.items():
            if future.done() and not future.cancelled() and index.missing(row):
                index.record(runner, row, future)
        raise


class LocalRunner:
    """Runs a sweep's runs here, `jobs` at a time: on persistent graphs (one worker process
    each, composed), or each in processes of its own (`fresh_processes`)."""

    def __init__(self, jobs, fresh_processes):
        self.interrupt = threading.Event()
        self.pool = ThreadPoolExecutor(max_workers=jobs)
        self.graphs = None if fresh_processes else GraphPool(jobs)

    def submit(self, config):
        # A timing study's run needs the processes it names, and no persistent graph's; a
        # node of the user's own cannot be composed.
        on_graph = self.graphs and not config.own_processes
        start = self.graphs.run if on_graph else run
        return self.pool.submit(lambda: measured(start(config, self.interrupt)))

    as_completed = staticmethod(as_completed)

    @staticmethod
    def collect(future, bag):
        return future.result()

    @staticmethod
    def release(future):
        """Nothing to give back: the result is in this process."""

    def stop(self, futures):
        """Stop the runs under way (their bags are closed, marked incomplete), start no
        other."""
        self.interrupt.set()
        self.pool.shutdown(wait=True, cancel_futures=True)

    def close(self):
        self.pool.shutdown(wait=True)
        if self.graphs:
            self.graphs.close()


@contextmanager
def written_by_this_sweep(out: Path):
    """Hold the folder `out` (a lock on the folder itself, which its listing does not
    show) while the block runs: a second sweep into it at the same time would run the same
    runs into the same bags and write the index over this one's.  A file system that
    cannot lock a folder (some network ones: NFS takes no exclusive lock on a descriptor
    opened to read) leaves it unheld: the sweep runs all the same."""
    folder = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(folder, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ParameterError(f'out: {out} is being written by another sweep; wait for it '
                                 'to end, or give another folder') from None
        except OSError:  # no locks here (EBADF, ENOLCK, ENOSYS...): not held
            pass
        yield
    finally:
        os.close(folder)


def sweep(spec: 'SweepSpec', out: str | Path, jobs: int | None = None,
          progress: bool = True, fresh_processes: bool = False,
          scheduler: str | None = None) -> list[dict]:
    """Run every run of `spec` under `out`, `jobs` at a time, on persistent graphs (or
    each in fresh processes), or as tasks on the Dask cluster at `scheduler`; skip those
    already finished.  Returns the index rows (also written to out/index.csv)."""
    spec.validated()
    out = Path(out)
    names = [name for name, *_ in spec.runs()]
    with ExitStack() as ending:  # however the sweep ends: its runner closed, its folder freed
        if scheduler:
            from .cluster import ClusterRunner
            runner = ClusterRunner(scheduler)  # refused (exit 2) before anything runs
            ending.callback(runner.close)
        out.mkdir(parents=True, exist_ok=True)
        ending.enter_context(written_by_this_sweep(out))
        rows, todo = plan(spec, out)
        if not scheduler:
            # A timing study's runs, one at a time, each in processes of its own: not even an
            # idle persistent graph beside them (docs/real-time.md).
            timing = any(config.timing_study for _, config in todo)
            jobs = 1 if timing else min(jobs or os.cpu_count() or 1, max(len(todo), 1))
            runner = LocalRunner(jobs, fresh_processes or timing)
            ending.callback(runner.close)
        index = SweepIndex(out, names, rows)
        bar = progress_bar(len(todo), 'sweep', 'run', disable=not progress)
        if scheduler:
            bar.write(runner.dashboard_line())
        try:
            run_all(runner, todo, index, bar)
        finally:
            index.write()  # whatever ends the sweep, no finished run's row is lost
            bar.close()
        return index.ordered()
