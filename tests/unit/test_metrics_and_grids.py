"""Metrics against known answers; the paper's grid and grid files."""

import math

import numpy as np
import pytest

from vdp_bringup.analysis.metrics import (
    control_effort,
    convergence_time,
    radius_error,
    relative_error,
    rms_error,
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
