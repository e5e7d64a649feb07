"""Metrics against known answers; the paper's grid and grid files."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vdp_bringup.analysis.metrics import (
    DIVERGED_METRICS,
    RunMetrics,
    control_effort,
    convergence_time,
    force_change,
    holds,
    limit_share,
    radius_error,
    relative_error,
    rms_error,
    run_metrics,
    velocity_error,
)
from vdp_bringup.study import Case, paper_cases
from vdp_bringup.sweep import SweepSpec, grid_from_mapping
from vdp_plant.errors import ParameterError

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


def test_velocity_error_chattering_and_time_at_the_limit_on_known_signals():
    """Over the last 20 s (t >= 30 of 50: samples 3000-5000, the steps 3000-4999)."""
    vd = L * np.cos(T)
    assert velocity_error(T, vd + 0.3 * L, vd, L) == pytest.approx(0.3)
    noisy = vd + np.where(T >= 30.0, 0.1 * L * (-1.0) ** np.arange(len(T)), 0.0)
    assert velocity_error(T, noisy, vd, L) == pytest.approx(0.1)  # the window only
    # A force that swings +-3 N each step in the window: every change there is 6 N, and
    # what it did before (a ramp of 1 N a step) does not count.
    force = np.where(T >= 30.0, 3.0 * (-1.0) ** np.arange(len(T)), np.arange(len(T)) * 1.0)
    assert force_change(T, force) == pytest.approx(6.0)
    assert force_change(T, np.full(len(T), 7.0)) == 0.0
    # 500 of the window's 2000 steps at +-40 N, the rest below; the last state (no step
    # after it) does not count even at the limit.
    held = np.zeros(len(T))
    held[3000:3250], held[3250:3500], held[-1] = 40.0, -40.0, 40.0
    assert limit_share(T, held, 40.0) == pytest.approx(500 / 2000)
    assert limit_share(T, held, 0.0) == 0.0  # no limit: never at it


def test_run_metrics_carry_the_quality_measures_and_a_diverged_run_fails_them():
    vd = L * np.cos(T)
    m = run_metrics(T, XD, vd + 0.02 * L, XD, np.full(len(T), 2.0), L, vd, 2.0)
    assert (m.vel_rms_last20, m.force_change_last20, m.at_limit_last20) == \
        (pytest.approx(0.02), 0.0, 1.0)
    assert math.isnan(run_metrics(T, XD, vd, XD, np.zeros(len(T)), L).vel_rms_last20)
    assert DIVERGED_METRICS.vel_rms_last20 == math.inf and not DIVERGED_METRICS.converged


def test_holds_needs_the_position_the_velocity_and_a_force_near_the_references():
    base = dict(relerr=0.0, rms_last20=0.01, radius_err_last20=0.0, converge_time_1pct=0.0,
                effort=1.0, converged=True)
    ok = RunMetrics(**base, vel_rms_last20=0.0499, force_change_last20=5.0)
    reference = RunMetrics(**base, vel_rms_last20=0.0, force_change_last20=0.5)
    assert holds(ok, reference) is True  # 5 N a step = 10 x 0.5 N: at the bound
    assert holds(replace(ok, force_change_last20=5.01), reference) is False
    assert holds(replace(ok, vel_rms_last20=0.05), reference) is False  # x' off by 5% of L
    assert holds(replace(ok, converged=False), reference) is False
    assert holds(ok, None) is None  # nothing to judge the force by
    assert holds(replace(ok, converged=False), None) is False  # failed before the force
    assert holds(ok, replace(reference, force_change_last20=math.nan)) is None


def test_the_robustness_table_says_which_runs_hold_against_c_in_the_same_case_and_loop():
    from vdp_bringup.analysis.runs import analyze_arrays
    from vdp_bringup.analysis.tables import robustness_table
    vd = L * np.cos(T)

    def run(controller, swing, variant=None):  # on the trajectory, its force +-swing a step
        force = 10.0 + swing * (-1.0) ** np.arange(len(T))
        return analyze_arrays(controller, controller, 1.0, L, T, XD, vd, force, XD,
                              variant=variant, vd=vd)
    runs = [run('c', 0.25), run('ampc', 2.6), run('dpc', 2.4),  # C changes 0.5 N a step
            run('c', 5.0, {'noise_std': 0.05}), run('ampc', 20.0, {'noise_std': 0.05})]
    header, lines = robustness_table(runs)
    verdicts = {(line[1], line[2]): line[header.index('holds')] for line in lines}
    assert verdicts == {('C', 'nominal'): 'yes', ('AMPC', 'nominal'): 'no',
                        ('DPC', 'nominal'): 'yes', ('C', 'noise_std=0.05'): 'yes',
                        ('AMPC', 'noise_std=0.05'): 'yes'}  # 40 N against C's 10 N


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
