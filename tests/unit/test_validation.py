import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vdp_plant.errors import ParameterError
from vdp_plant.timebase import seconds, time_grid
from vdp_plant.validation import finite_number, one_of


@pytest.mark.parametrize('value, message', [
    ('abc', "mu: must be a finite number, got 'abc'"),
    (float('nan'), 'mu: must be a finite number, got nan'),
    ('inf', "mu: must be a finite number, got 'inf'"),
    (True, 'mu: must be a finite number, got True'),
    (None, 'mu: must be a finite number, got None'),
])
def test_non_numbers_are_refused_by_name(value, message):
    with pytest.raises(ParameterError) as error:
        finite_number('mu', value)
    assert str(error.value) == message


def test_sign_constraints():
    assert finite_number('mu', '0', nonnegative=True) == 0.0
    with pytest.raises(ParameterError, match='dt: must be > 0, got 0'):
        finite_number('dt', 0, positive=True)
    with pytest.raises(ParameterError, match='mu: must be >= 0'):
        finite_number('mu', -1.0, nonnegative=True)


def test_time_grid_of_the_paper():
    grid = time_grid(0.01, 50.0)
    assert (grid.dt_ns, grid.n_steps) == (10_000_000, 5000)
    assert grid.t(5000) == 50.0 and grid.t(1) == 0.01
    assert grid.t(333) == seconds(333 * 10_000_000)


@pytest.mark.parametrize('dt, t_end, message', [
    (0.03, 1.0, 'dt: must divide t_end'),
    (0.0, 1.0, 'dt: must be > 0'),
    (0.01, -5, 't_end: must be > 0'),
    (1e-12, 1.0, 'dt: must be a whole number of nanoseconds'),
    ('x', 1.0, "dt: must be a finite number, got 'x'"),
    # Found by the property test below: an overflow, not a one-line error, before.
    (1.797693134862316e+299, 1.0, 'dt: must divide t_end'),
    (0.01, 2.0**31, r"t_end: must be at most 2147483647 s \(a stamp's seconds are an int32\)"),
])
def test_bad_grids_are_refused(dt, t_end, message):
    with pytest.raises(ParameterError, match=message):
        time_grid(dt, t_end)


def test_one_of_lists_the_choices():
    with pytest.raises(ParameterError, match="controller: must be one of ff, fb, got 'x'"):
        one_of('controller', 'x', ('ff', 'fb'))


anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(),
                     st.text(max_size=12), st.none(), st.booleans())


@given(dt=anything, t_end=anything)
def test_time_grid_gives_a_grid_or_a_one_line_error(dt, t_end):
    try:
        grid = time_grid(dt, t_end)
    except ParameterError as error:
        assert '\n' not in str(error) and str(error).split(':')[0] in ('dt', 't_end')
    else:
        assert grid.n_steps >= 1 and grid.dt_ns >= 1
        assert math.isclose(grid.t_end, float(t_end), rel_tol=1e-6)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=64)


@given(values=st.lists(finite_or_not, min_size=0, max_size=12), lam=anything)
def test_metrics_give_finite_numbers_or_a_one_line_error(values, lam):
    from vdp_bringup.analysis.metrics import run_metrics
    n = len(values)
    t = [0.01 * k for k in range(n)]
    try:
        metrics = run_metrics(t, values, values[::-1], [1.0] * n, values, lam, [0.5] * n, 1.0)
    except ParameterError as error:
        assert '\n' not in str(error)
    else:
        # NaN by definition: a time to converge that never came, the change of a force
        # held over fewer than two steps.
        may_be_nan = {'converge_time_1pct'} | ({'force_change_last20'} if n < 3 else set())
        assert all(math.isfinite(v) or k in may_be_nan and math.isnan(v)
                   for k, v in metrics.items() if k not in ('converged', 'relerr'))
