"""Monte Carlo studies: seed ranges on the sweep's axis, and repeated runs reported as
distributions rather than one row each."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vdp_bringup.analysis.runs import analyze_arrays
from vdp_bringup.analysis.tables import distribution_table, repeated_groups
from vdp_bringup.study import axis_values
from vdp_plant.errors import ParameterError

T = np.arange(0, 3001) * 0.01


def noisy_run(seed, offset, controller='c', noise_std=0.05):
    """A run whose error over the last 20 s is the constant `offset`."""
    xd = 5.0 * np.sin(T)
    x = xd + offset
    return analyze_arrays(f'{controller}{seed}', controller, 1.0, 5.0, T, x, np.gradient(x, T),
                          np.zeros_like(T), xd,
                          variant={'noise_std': noise_std, 'noise_seed': seed})


def test_seed_ranges_are_written_out():
    assert axis_values('noise_seed', ['0:3', '7']) == [0, 1, 2, 7]
    assert axis_values('noise_std', ['0:3']) == ['0:3']  # only seeds have ranges
    with pytest.raises(ParameterError, match="noise_seed takes whole numbers or ranges A:B"):
        axis_values('noise_seed', ['a:b'])
    with pytest.raises(ParameterError, match='range .* is empty'):
        axis_values('noise_seed', ['5:5'])


def test_repeated_runs_give_one_row_of_their_distribution():
    offsets = [0.01, 0.02, 0.04, 0.08, 0.5]  # RMS / L: 0.002 ... 0.1 (the last fails)
    runs = [noisy_run(seed, off) for seed, off in enumerate(offsets)]
    runs += [noisy_run(0, 0.01, 'ff'), noisy_run(0, 0.01, noise_std=0.1)]  # alone: no group
    groups = repeated_groups(runs)
    assert len(groups) == 1 and len(next(iter(groups.values()))) == 5
    header, lines = distribution_table(groups)
    assert header[3:] == ['runs', 'mean RMS error / L', 'std', 'p5', 'median', 'p95',
                          'converged share']
    (line,) = lines
    assert line[:4] == ['mu=1, L=5', 'C', 'noise_std=0.05', '5']
    errors = np.array(offsets) / 5.0
    want = [errors.mean(), errors.std(), *np.percentile(errors, [5, 50, 95]), 0.8]
    assert_allclose([float(v) for v in line[4:]], want, atol=1e-4)
