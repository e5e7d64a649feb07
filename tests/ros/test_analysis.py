"""Metrics against known answers, bag analysis against in-memory analysis, the sweep and
its report over DDS."""

import csv
import shutil

import numpy as np
import pytest
from numpy.testing import assert_equal

from vdp_bringup.analysis.loading import load_runs
from vdp_bringup.analysis.records import FIELDS, read_run
from vdp_bringup.analysis.report import write_report
from vdp_bringup.analysis.runs import analyze_arrays, analyze_bag
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.study import Case
from vdp_bringup.sweep import METRIC_FIELDS, SweepSpec, sweep, write_index
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.bag_columns import read_columns
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid
from vdp_plant.topics import RUN_INFO, RUN_STATUS

T = np.arange(0, 5001) * 0.01
L = 5.0
XD = L * np.sin(T)


def test_analysis_of_a_bag_equals_analysis_of_the_same_loop_in_memory(tmp_path):
    config = RunConfig(bag=str(tmp_path / 'c'), controller='c', mu=1.0, lam=L, t_end=10.0)
    assert run(config).ok
    # A run's bag is read by the fast walk, every column checked against rosbags.
    assert read_columns(config.bag, FIELDS, {RUN_INFO, RUN_STATUS}).read_by == 'columns'

    from_bag = analyze_bag(config.bag)
    gains = resolve_gains('cooper2017', 1.0)
    traj = simulate(make_control_law('c', L, 1.0, gains), time_grid(0.01, 10.0), 1.0)
    t = np.array(traj.t)
    in_memory = analyze_arrays('c', 'c', 1.0, L, t, np.array(traj.x), np.array(traj.v),
                               np.array(traj.force), L * np.sin(t), vd=L * np.cos(t))
    assert from_bag.metrics == in_memory.metrics
    assert from_bag.controller == 'c' and from_bag.case == Case(1.0, L)
    assert from_bag.timing['loop_wall_s'] > 0 and from_bag.timing['control_compute_s'] > 0


def numbers(row):
    """An index row's metric columns as the values they were written from."""
    return {name: row[name] == 'True' if name == 'converged' else float(row[name])
            for name in METRIC_FIELDS}


def tear_after_the_first_chunk(mcap):
    """Cut an MCAP file a few bytes into the record after its first chunk, as a recorder
    killed while writing it leaves it."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    with open(mcap, 'rb') as stream:  # the reader reads a record at a time: tell() is its end
        end = next(stream.tell() for record in StreamReader(stream, emit_chunks=True).records
                   if isinstance(record, Chunk))
    mcap.write_bytes(mcap.read_bytes()[:end + 5])


def test_small_sweep_gives_an_index_and_a_complete_report(tmp_path):
    spec = SweepSpec(cases=[Case(1.0, 3.0), Case(1.0, 5.0)], controllers=['ff', 'c'], t_end=5.0)
    rows = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    with open(tmp_path / 'runs' / 'index.csv', newline='') as stream:
        index = list(csv.DictReader(stream))
    assert [r['name'] for r in index] == ['ff_mu1_lam3', 'c_mu1_lam3', 'ff_mu1_lam5',
                                          'c_mu1_lam5']
    assert all(r['status'] == 'finished' and r['steps'] == '501' for r in index), rows
    # Every run's metrics are in its row, as its bag gives them.
    assert list(index[0])[-len(METRIC_FIELDS):] == list(METRIC_FIELDS)
    for row in index:
        assert_equal(numbers(row), dict(analyze_bag(row['bag']).metrics))  # NaN equals NaN
    # A second sweep keeps the finished bags, and their metrics, from the old index or,
    # where it has none (an index written before it had them), from the bags.
    again = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    assert {r['reason'] for r in again} == {'kept from an earlier sweep'}
    assert_equal([numbers(r) for r in again], [numbers(r) for r in index])
    write_index(tmp_path / 'runs', [{**row, **dict.fromkeys(METRIC_FIELDS, '')} for row in index])
    kept = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    assert_equal([numbers(r) for r in kept], [numbers(r) for r in index])

    # One bag truncated: reported by name and skipped, the rest analysed.
    shutil.copytree(tmp_path / 'runs' / 'c_mu1_lam5', tmp_path / 'runs' / 'broken')
    (mcap,) = (tmp_path / 'runs' / 'broken').glob('*.mcap')
    mcap.write_bytes(mcap.read_bytes()[:len(mcap.read_bytes()) // 2])
    # and one whose recorder never closed it (a killed run): no metadata.yaml, its file
    # torn after its first chunk
    shutil.copytree(tmp_path / 'runs' / 'c_mu1_lam5', tmp_path / 'runs' / 'unclosed')
    (tmp_path / 'runs' / 'unclosed' / 'metadata.yaml').unlink()
    tear_after_the_first_chunk(next((tmp_path / 'runs' / 'unclosed').glob('*.mcap')))
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 4
    assert len(problems) == 2 and problems[0].startswith('broken: unreadable')
    assert problems[1].startswith('unclosed: not finalized (no metadata.yaml: its recorder '
                                  'was stopped before closing it); ')
    assert int(problems[1].split('; ')[1].split()[0]) > 0  # messages it still holds
    # What it holds is read as a stream (vdp show does): the states up to its torn chunk.
    runs = tmp_path / 'runs'
    kept, whole = read_run(runs / 'unclosed'), read_run(runs / 'c_mu1_lam5')
    assert 0 < len(kept.t) <= len(whole.t) and kept.custom == {}
    assert np.array_equal(kept.x, whole.x[:len(kept.t)])
    for name in ('table4_relative_error.csv', 'robust_metrics.csv', 'computation_time.csv',
                 'paper_comparison.csv', 'phase_L.png', 'acceleration_L.png', 'phase_mu.png',
                 'acceleration_mu.png', 'time_history_benchmark.png', 'report.md'):
        assert (tmp_path / 'report' / name).stat().st_size > 0, name
    report = (tmp_path / 'report' / 'report.md').read_text()
    assert 'broken: unreadable' in report and '![phase_L.png](phase_L.png)' in report
    with open(tmp_path / 'report' / 'table4_relative_error.csv', newline='') as stream:
        table = list(csv.reader(stream))
    assert table[0] == ['case', 'FF', 'C'] and [r[0] for r in table[1:]] == \
        ['L = 3', 'L = 5', 'mu = 1']


def test_folder_without_bags_and_bag_of_another_program(tmp_path):
    assert load_runs(tmp_path) == ([], [])
    from vdp_plant.bag import BagWriter, offered_qos
    writer = BagWriter(tmp_path / 'other')
    writer.add_topic('/chatter', 'std_msgs/msg/String',
                     offered_qos('keep_last', 10, 'reliable', 'volatile'))
    writer.close()
    runs, problems = load_runs(tmp_path)
    assert runs == [] and problems == ['other: not a vdp-control run (no states or run info)']


def test_a_monte_carlo_sweep_is_reported_as_distributions(tmp_path):
    import subprocess
    from pathlib import Path
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    done = subprocess.run([str(vdp), 'sweep', '--mu', '1', '--controllers', 'c', '--t-end', '21',
                           '--vary', 'noise_std=0.05', '--vary', 'noise_seed=0:3', '--quiet',
                           '--out', str(tmp_path / 'runs')], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report', jobs=2)
    assert count == 3 and not problems
    assert 'distribution.csv' in files and 'distribution.png' in files
    assert 'robustness.csv' not in files  # every varied run is in a distribution
    with open(tmp_path / 'report' / 'distribution.csv', newline='') as stream:
        (row,) = list(csv.DictReader(stream))
    errors = [analyze_bag(tmp_path / 'runs' / f'c_mu1_lam5_noise_std0.05_noise_seed{seed}')
              .metrics['rms_last20'] for seed in range(3)]
    assert len(set(errors)) == 3  # three seeds, three noise sequences
    assert row['runs'] == '3' and float(row['mean RMS error / L']) == \
        pytest.approx(np.mean(errors), abs=1e-4)
    assert float(row['converged share']) == 1.0


@pytest.fixture(scope='module')
def one_bag(tmp_path_factory):
    config = RunConfig(bag=str(tmp_path_factory.mktemp('one') / 'ff'), controller='ff',
                       t_end=0.5)
    assert run(config).ok
    return config.bag


def without(path):
    """A run info edit: the key at `path` ('parameters.lam') of the controller's removed."""
    *parents, key = path.split('.')

    def edit(info):
        if info.get('role') == 'controller':
            inner = info
            for parent in parents:
                inner = inner[parent]
            del inner[key]
        return info
    return edit


@pytest.mark.parametrize('key', ['controller', 'parameters', 'parameters.lam'])
def test_a_controller_run_info_without_a_key_the_analysis_needs_is_refused(tmp_path, one_bag,
                                                                          key):
    """docs/protocol.md: the analysis and `vdp show` refuse such a bag in one line naming the
    key (the bag itself is otherwise the run's, message for message)."""
    import subprocess
    from pathlib import Path

    from helpers import rewritten_bag, step_payloads
    rewritten_bag(one_bag, tmp_path / 'copy', lambda info: info)  # the copy alone is fine
    assert step_payloads(tmp_path / 'copy') == step_payloads(one_bag)
    assert load_runs(tmp_path)[1] == []
    folder = tmp_path / 'runs'
    folder.mkdir()
    rewritten_bag(one_bag, folder / 'edited', without(key))
    said = (f"edited: the controller's run info lacks {key!r} (docs/protocol.md says what a "
            "run info holds)")
    assert load_runs(folder) == ([], [said])
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    shown = subprocess.run([str(vdp), 'show', str(folder / 'edited')], capture_output=True,
                           text=True, timeout=120)
    assert shown.returncode == 2
    assert shown.stderr.strip() == f"vdp show: error: bag: {folder / 'edited'}: " + \
        said.removeprefix('edited: ')
