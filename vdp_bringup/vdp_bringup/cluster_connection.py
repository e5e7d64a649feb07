"""The client's connection to a Dask cluster and how a bag travels to and from its
workers: below both the sweeps on a cluster (cluster.py) and the analysis on one
(analysis/on_cluster.py)."""

import argparse
import shutil
from pathlib import Path

from vdp_plant.errors import ParameterError

from .cluster_tls import client_security

CONNECT_TIMEOUT_S = 5.0


def scheduler_address(text: str) -> str:
    """argparse type of --scheduler: tcp://HOST:PORT or tls://HOST:PORT."""
    scheme, sep, rest = text.partition('://')
    host, colon, port = rest.rpartition(':')
    if scheme not in ('tcp', 'tls') or not sep or not colon or not host or \
            not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f'must be tcp://HOST:PORT or tls://HOST:PORT, '
                                         f'got {text!r}')
    return text


def connect(address: str):
    """A Client of the scheduler at `address`, with the TLS certificates of Dask's
    configuration for tls:// (cluster_tls.py); a ParameterError (exit 2) if none answers
    or it refuses this client."""
    from distributed import Client
    from distributed.comm.core import FatalCommClosedError
    security = client_security(address)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False,
                      security=security)
    except FatalCommClosedError as error:  # the TLS handshake failed: not a missing server
        why = getattr(error.__cause__, 'verify_message', None) or error
        raise ParameterError(f'scheduler: {address} and this client do not accept each '
                             f"other's TLS certificates (a set of another CA?): {why}") from None
    except (OSError, TimeoutError) as error:
        raise ParameterError(f'scheduler: no Dask scheduler answers at {address} (within '
                             f'{CONNECT_TIMEOUT_S:g} s: {type(error).__name__})') from None


def bag_files(bag: str | Path) -> dict:
    """{file name: bytes} of a bag's folder ({} if there is none): how a bag travels."""
    bag = Path(bag)
    return {p.name: p.read_bytes() for p in bag.iterdir() if p.is_file()} \
        if bag.is_dir() else {}


def write_bag_files(bag: str | Path, files: dict) -> None:
    """Write a bag's `files` as the folder `bag`, which appears whole or not at all."""
    bag = Path(bag)
    partial = bag.with_name(bag.name + '.part')
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for name, data in files.items():
        (partial / name).write_bytes(data)
    partial.rename(bag)


def worker_directory() -> str:
    """This Dask worker's own folder, where its tasks keep their files: Dask removes it
    when the worker closes, and a killed worker's when the next one starts beside it (its
    nanny's restart), so that a killed task leaves no bag behind."""
    from distributed import get_worker
    return get_worker().local_directory
