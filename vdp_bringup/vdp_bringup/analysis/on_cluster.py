"""The analysis of bags as tasks on a Dask cluster: each bag travels to a worker as its
files and comes back as its metrics and arrays (or its problem line)."""

import shutil
import tempfile
from pathlib import Path

from ..cluster_connection import bag_files, connect, worker_directory, write_bag_files
from .runs import analyzed_or_problem


def analyze_task(name: str, files: dict):
    """analyzed_or_problem of a bag sent as its files (written into the worker's own
    folder)."""
    folder = Path(tempfile.mkdtemp(prefix='vdp-analyze-', dir=worker_directory()))
    try:
        write_bag_files(folder / name, files)
        return analyzed_or_problem(folder / name)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def analyze_on_cluster(address: str, bags: list, in_flight: int = 32) -> list:
    """analyzed_or_problem of each bag, as tasks on the cluster, in the order of `bags`.
    Each bag travels as its files, so the workers need not see the client's file system;
    at most `in_flight` bags are held in memory at once."""
    from distributed import as_completed
    client = connect(address)
    results, waiting = [None] * len(bags), list(enumerate(bags))[::-1]

    def submit():
        position, bag = waiting.pop()
        future = client.submit(analyze_task, Path(bag).name, bag_files(bag), pure=False)
        positions[future.key] = position
        return future
    try:
        positions = {}
        running = as_completed([submit() for _ in range(min(in_flight, len(waiting)))],
                               loop=client.loop)
        for future in running:
            results[positions.pop(future.key)] = future.result()
            future.release()
            if waiting:
                running.add(submit())
        return results
    finally:
        client.close()
