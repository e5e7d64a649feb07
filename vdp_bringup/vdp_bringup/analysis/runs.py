"""Offline analysis of recorded runs: the bags alone (and the learned controllers'
checkpoints' training metadata) give every number of the report; nothing is simulated again.

`analyze_bag(path)` gives one run's metrics; loading.py's `load_runs(folders)` all runs
of one or more sweeps with the bags that could not be read, in parallel or on a cluster;
tables.py, figures.py and report.py turn them into the report.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vdp_plant.bag import bag_closed, salvageable_messages
from vdp_plant.dynamics import vdp_acceleration
from vdp_plant.errors import ParameterError

from ..study import Case, recorded_variant
from .metrics import DIVERGED_METRICS, RunMetrics, run_metrics
from .real_time import with_desired_filled, with_wall_clock
from .records import read_run, run_info_gap


class BagProblem(Exception):
    """A bag that cannot be analysed; str() names it and says why."""


@dataclass
class AnalyzedRun:
    name: str
    controller: str
    case: Case
    status: str
    metrics: RunMetrics  # of the plant's realized trajectory
    network_metrics: RunMetrics = None  # PIDOC: of the network's own trajectory (the paper's)
    timing: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict, repr=False)
    variant: dict = field(default_factory=dict)  # how the run differs from the paper's setting
    wall_clock: dict = field(default_factory=dict)  # its timing summary, on the wall clock
    backend: str = 'dds'  # how its nodes reached each other (axes.BACKENDS), from vdp.launch


def analyze_arrays(name, controller, mu, lam, t, x, v, force, xd, xp=None, vp=None,
                   status='finished', timing=None, variant=None, vd=None, force_limit=0.0):
    """The metrics of one run from its arrays (what analyze_bag reads from a bag); `force`
    is what the actuator applied over the step from each state, which the effort, the
    chattering and the share at `force_limit` count; `vd`, the desired velocity."""
    # x'' of the plant at each state under the force applied from it
    arrays = {'t': t, 'x': x, 'v': v, 'a': vdp_acceleration(x, v, force, mu), 'force': force,
              'xd': xd}
    network = None
    if xp is not None and np.isfinite(xp).all():
        arrays.update(xp=xp, vp=vp)
        network = run_metrics(t, xp, vp, xd, force, lam)
    return AnalyzedRun(name, controller, Case(mu, lam), status,
                       run_metrics(t, x, v, xd, force, lam, vd, force_limit), network,
                       timing or {}, arrays, variant or {})


def analyze_bag(path: str | Path, metadata: dict | None = None) -> AnalyzedRun:
    """The analysed run of the bag at `path`, from its `metadata` (bag_metadata) where the
    caller has read it already."""
    path = Path(path)
    if not bag_closed(path) and any(path.glob('*.mcap')):
        # A run killed before its recorder closed the bag (a timed-out composed run):
        # what it recorded is on disk, but without the summary the reader needs.
        raise BagProblem(f'{path.name}: not finalized (no metadata.yaml: its recorder was '
                         f'stopped before closing it); {salvageable_messages(path)} messages '
                         'can be read from its MCAP file as a stream')
    try:
        record = read_run(path, metadata)
    except Exception as error:  # noqa: BLE001 - every unreadable bag is reported the same way
        raise BagProblem(f'{path.name}: unreadable ({type(error).__name__}: '
                         f'{str(error).splitlines()[0] if str(error) else "no detail"})') from None
    if not len(record.t) or 'plant' not in record.run_info or \
            'controller' not in record.run_info:
        raise BagProblem(f'{path.name}: not a vdp-control run (no states or run info)')
    gap = run_info_gap(record.run_info)
    if gap:
        raise BagProblem(f'{path.name}: {gap}')
    status = record.run_status.state or 'unfinished'
    if status == 'diverged':
        return with_wall_clock(diverged_run(path.name, record), record)
    if status != 'finished':
        raise BagProblem(f"{path.name}: the run did not finish ({status}: "
                         f"{record.run_status.reason or 'no final status'})")
    plant, controller = record.plant_info, record.controller_info
    if record.timing:  # on the wall clock a state may go unanswered: the plant held on
        record = with_desired_filled(record, controller.parameters['lam'])
    elif np.isnan(record.force).any() or np.isnan(record.xd).any():
        raise BagProblem(f'{path.name}: a step lacks its command or desired trajectory')
    plant_stats, controller_stats = record.stats('plant').values, record.stats('controller').values
    timing = {'loop_wall_s': plant_stats.get('loop_wall_s', float('nan')),
              'control_compute_s': controller_stats.get('compute_s', float('nan')),
              'control_steps': controller_stats.get('steps', 0),
              'checkpoint': controller.extra.get('checkpoint', '')}
    try:
        run = analyze_arrays(
            path.name, controller.controller, plant.parameters['mu'],
            controller.parameters['lam'], record.t, record.x, record.v, record.applied,
            record.xd, record.xp, record.vp, status, timing,
            recorded_variant(plant.parameters, controller.parameters, record.launch,
                             plant.extra.get('perturbations')),
            vd=record.vd, force_limit=plant.parameters.get('force_limit', 0.0))
    except ParameterError as error:
        raise BagProblem(f'{path.name}: {error}') from None
    run.backend = record.launch.get('backend', 'dds')
    return with_wall_clock(run, record)


def diverged_run(name: str, record) -> AnalyzedRun:
    """A run the plant ended as diverged: in a study, a run that did not converge."""
    plant, controller = record.plant_info, record.controller_info
    return AnalyzedRun(name, controller.controller,
                       Case(plant.parameters['mu'], controller.parameters['lam']), 'diverged',
                       DIVERGED_METRICS,
                       variant=recorded_variant(plant.parameters, controller.parameters,
                                                record.launch, plant.extra.get('perturbations')),
                       backend=record.launch.get('backend', 'dds'))


def find_bags(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if (folder / 'metadata.yaml').exists():
        return [folder]
    return sorted(p for p in folder.iterdir()
                  if p.is_dir() and ((p / 'metadata.yaml').exists() or any(p.glob('*.mcap'))))


def analyzed_or_problem(path: str | Path, metadata: dict | None = None) -> 'AnalyzedRun | str':
    """analyze_bag(path, metadata), or the problem line of a bag that cannot be analysed."""
    try:
        return analyze_bag(path, metadata)
    except BagProblem as problem:
        return str(problem)


def folder_list(folders: str | Path | list) -> list:
    """One folder or several, as a list."""
    return [folders] if isinstance(folders, (str, Path)) else list(folders)
