"""What every way of running a run does first: its bag's path made ready, its time limit."""

import shutil
from pathlib import Path

from vdp_plant.errors import ParameterError

from .config import RunConfig
from .result import logs_folder


def prepare_bag_path(bag, overwrite):
    path = Path(bag)
    if path.exists():
        if not overwrite:
            raise ParameterError(f'bag: {path} exists already; choose a new path or overwrite')
        if not path.is_dir() or not (path / 'metadata.yaml').exists() and \
                not any(path.glob('*.mcap')):
            raise ParameterError(f'bag: {path} exists and is not a bag; not overwriting it')
        shutil.rmtree(path)
    if not path.parent.is_dir():
        raise ParameterError(f'bag: the folder {path.parent} does not exist')
    # The stacks of an earlier run of this bag would be taken for this run's.
    shutil.rmtree(logs_folder(path), ignore_errors=True)


def run_timeout(config: RunConfig, grid) -> float:
    """Wall seconds a run may take: its own limit, or one from its number of steps (and,
    on the wall clock, its length in wall time)."""
    on_wall_clock = grid.t_end / config.real_time_factor if config.clock == 'wall' else 0.0
    return config.timeout or 120.0 + 0.02 * grid.n_steps + on_wall_clock
