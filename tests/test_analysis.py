"""Metrics against known answers, bag analysis against in-memory analysis, the sweep and
its report over DDS."""

import csv
import math
import shutil

import numpy as np
import pytest

from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.analysis import analyze_arrays, analyze_bag, load_runs
from vdp_plant.closed_loop import simulate
from vdp_plant.launcher import RunConfig, run
from vdp_plant.metrics import (control_effort, convergence_time, radius_error, relative_error,
                               rms_error)
from vdp_plant.report import write_report
from vdp_plant.sweep import Case, SweepSpec, grid_from_mapping, paper_cases, sweep
from vdp_plant.timebase import time_grid
from vdp_plant.validation import ParameterError

T = np.arange(0, 5001) * 0.01
L = 5.0
XD = L * np.sin(T)


def test_relative_error_of_a_ten_percent_overshoot_is_ten_percent():
    assert relative_error(1.1 * XD, XD, L) == pytest.approx(0.1, rel=1e-12)


def test_relative_error_leaves_out_only_the_exact_zero_of_x_d():
    x = XD + 0.01
    keep = T > 0
    assert relative_error(x, XD, L) == pytest.approx(np.mean(np.abs(0.01 / XD[keep])))


def test_rms_radius_convergence_and_effort_on_known_signals():
    assert rms_error(T, XD + 0.05 * L, XD, L) == pytest.approx(0.05)
    grown = (L + 0.2) / L
    assert radius_error(T, grown * XD, grown * L * np.cos(T), L) == pytest.approx(0.2 / L)
    decaying = XD + L * np.exp(-T)  # within 1% of L once e^-t <= 0.01, t >= ln 100
    first = T[np.argmax(np.exp(-T) <= 0.01)]
    assert convergence_time(T, decaying, XD, L) == pytest.approx(first)
    assert math.isnan(convergence_time(T, XD + L, XD, L))
    assert control_effort(T[:1001], np.full(1001, 2.0)) == pytest.approx(40.0)


def test_paper_grid_has_ten_distinct_cases():
    cases = paper_cases()
    assert len(cases) == 10 and Case(1.0, 5.0) in cases and Case(10.0, 5.0) in cases
    assert len(SweepSpec(cases).runs()) == 40


def test_grid_files_are_checked_key_by_key():
    spec = grid_from_mapping({'mu': [1, 3], 'lam': 5, 'controllers': ['ff'], 't_end': 5}, 'g')
    assert spec.cases == [Case(1.0, 5.0), Case(3.0, 5.0)] and spec.t_end == 5.0
    with pytest.raises(ParameterError, match="grid: unknown key 'lambda' in g.yaml"):
        grid_from_mapping({'lambda': [1]}, 'g.yaml')
    with pytest.raises(ParameterError, match='controllers: must be one of'):
        grid_from_mapping({'controllers': ['lqg']}, 'g.yaml')


def test_analysis_of_a_bag_equals_analysis_of_the_same_loop_in_memory(tmp_path):
    config = RunConfig(bag=str(tmp_path / 'c'), controller='c', mu=1.0, lam=L, t_end=10.0)
    assert run(config).ok
    from_bag = analyze_bag(config.bag)
    gains = resolve_gains('cooper2017', 1.0)
    traj = simulate(make_control_law('c', L, 1.0, gains), time_grid(0.01, 10.0), 1.0)
    t = np.array(traj.t)
    in_memory = analyze_arrays('c', 'c', 1.0, L, t, np.array(traj.x), np.array(traj.v),
                               np.array(traj.force), L * np.sin(t))
    assert from_bag.metrics == in_memory.metrics
    assert from_bag.controller == 'c' and from_bag.case == Case(1.0, L)
    assert from_bag.timing['loop_wall_s'] > 0 and from_bag.timing['control_compute_s'] > 0


def test_small_sweep_gives_an_index_and_a_complete_report(tmp_path):
    spec = SweepSpec(cases=[Case(1.0, 3.0), Case(1.0, 5.0)], controllers=['ff', 'c'], t_end=5.0)
    rows = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    with open(tmp_path / 'runs' / 'index.csv', newline='') as stream:
        index = list(csv.DictReader(stream))
    assert [r['name'] for r in index] == ['ff_mu1_lam3', 'c_mu1_lam3', 'ff_mu1_lam5',
                                          'c_mu1_lam5']
    assert all(r['status'] == 'finished' and r['steps'] == '501' for r in index), rows
    # A second sweep keeps the finished bags.
    again = sweep(spec, tmp_path / 'runs', jobs=2, progress=False)
    assert {r['reason'] for r in again} == {'kept from an earlier sweep'}

    # One bag truncated: reported by name and skipped, the rest analysed.
    shutil.copytree(tmp_path / 'runs' / 'c_mu1_lam5', tmp_path / 'runs' / 'broken')
    (mcap,) = (tmp_path / 'runs' / 'broken').glob('*.mcap')
    mcap.write_bytes(mcap.read_bytes()[:len(mcap.read_bytes()) // 2])
    count, problems, files = write_report(tmp_path / 'runs', tmp_path / 'report')
    assert count == 4
    assert len(problems) == 1 and problems[0].startswith('broken: unreadable')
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
