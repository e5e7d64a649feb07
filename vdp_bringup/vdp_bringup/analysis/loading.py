"""Every run of one or more sweeps' folders, analysed here, in processes, or as tasks on
a Dask cluster (on_cluster.py), with the problem line of each bag that cannot be."""

from pathlib import Path

from .runs import AnalyzedRun, analyzed_or_problem, find_bags, folder_list
from .training import training_time


def load_runs(folders: str | Path | list, jobs: int = 1,
              scheduler: str | None = None) -> tuple[list[AnalyzedRun], list[str]]:
    """([AnalyzedRun], [problem line]) of every bag under `folders` (one or several), read
    by `jobs` processes here, or as tasks on the Dask cluster at `scheduler`."""
    bags = [bag for folder in folder_list(folders) for bag in find_bags(folder)]
    results = _analyzed(bags, jobs, scheduler)
    runs = [r for r in results if isinstance(r, AnalyzedRun)]
    for run in runs:  # here, not in the readers: torch loads each checkpoint once
        checkpoint = run.timing.get('checkpoint')
        run.timing['training_s'] = training_time(run.controller, checkpoint) \
            if checkpoint else 0.0
    return runs, [r for r in results if isinstance(r, str)]


def _analyzed(bags, jobs, scheduler):
    """analyzed_or_problem of each bag, in order: on the cluster, in processes, or here."""
    if scheduler:
        from .on_cluster import analyze_on_cluster
        return analyze_on_cluster(scheduler, bags)
    if jobs > 1 and len(bags) > 1:
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(min(jobs, len(bags))) as pool:
            return list(pool.map(analyzed_or_problem, bags, chunksize=4))
    return [analyzed_or_problem(bag) for bag in bags]
