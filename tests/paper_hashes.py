"""Hashes of the paper's sweep (FF, FB, C and PIDOC on the ten cases) from before the
registries replaced the hand-kept lists: the stamps, states and commands of every run, which
no refactoring may change (tests/unit/test_paper_hashes.py, tests/ros/test_paper_hashes_over_dds.py,
tests/ros/test_direct_backend.py).
PIDOC's ten are from 2026-12-24, when its network's products left BLAS (vdp_pidoc/inference.py:
OpenBLAS summed them one way on one thread and another on two, so that a process's thread
count changed its bags; the forces moved by 1.4e-10 at most, the states by 5.6e-12)."""

import hashlib
import json
from pathlib import Path

import numpy as np

HASHES = json.loads((Path(__file__).parent / 'data' / 'paper_hashes.json').read_text())


def loop_hash(stamps_ns, x, v, force) -> str:
    """sha256 of a run's stamps (int64 ns), true states and commanded forces (float64)."""
    digest = hashlib.sha256()
    for values, dtype in ((stamps_ns, np.int64), (x, np.float64), (v, np.float64),
                          (force, np.float64)):
        digest.update(np.ascontiguousarray(np.asarray(values, dtype=dtype)).tobytes())
    return digest.hexdigest()


def record_hash(record) -> str:
    """The hash of a run read back from its bag (analysis.records.read_run)."""
    return loop_hash(np.round(record.t * 1e9).astype(np.int64), record.x, record.v,
                     record.force)
