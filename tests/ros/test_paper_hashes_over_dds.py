"""The paper's benchmark case swept over DDS with the four controllers of the paper gives
the bags it gave before the registries (tests/paper_hashes.py), PIDOC included."""

from pathlib import Path

from paper_hashes import HASHES, record_hash

from vdp_bringup.analysis.records import read_run
from vdp_bringup.study import Case
from vdp_bringup.sweep import SweepSpec, sweep


def test_the_benchmark_case_swept_over_dds_hashes_as_before(tmp_path):
    rows = sweep(SweepSpec(cases=[Case(1.0, 5.0)]), tmp_path, jobs=2, progress=False)
    assert [row['status'] for row in rows] == ['finished'] * 4
    for controller in ('ff', 'fb', 'c', 'pidoc'):
        name = f'{controller}_mu1_lam5'
        assert record_hash(read_run(Path(tmp_path, name))) == HASHES[name], name
